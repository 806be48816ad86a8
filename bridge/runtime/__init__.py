"""The live bridge: the service's tick, the session a config builds, health and the cells'
health, and a calibration run live (docs/architecture.md)."""
