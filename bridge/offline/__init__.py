"""The estimator away from a device: replaying recordings, the real gaitpdb records, the second
load generator and the evaluation (docs/architecture.md)."""
