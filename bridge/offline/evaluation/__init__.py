"""``slipper-bridge evaluate``: the estimator modes measured on the scenario suite (``suite``)
and on what they were not tuned on: a randomised population of users from a second load
generator and the real records in subject-disjoint folds (``heldout``)."""

from bridge.offline.evaluation.suite import (
    REALISTIC,
    REFERENCE_FRACTION,
    SUITE,
    Case,
    Result,
    calibrate_sim,
    contacts,
    creep_m,
    evaluate,
    heading_change,
    legend,
    onsets,
    run_case,
    run_record,
    start_lag_s,
    still_t,
    stop_overrun_m,
    table,
    turn_first_s,
)

__all__ = ["REALISTIC", "REFERENCE_FRACTION", "SUITE",
           "Case", "Result", "calibrate_sim", "contacts", "creep_m",
           "evaluate", "heading_change", "legend", "onsets", "run_case", "run_record",
           "start_lag_s",
           "still_t", "stop_overrun_m", "table", "turn_first_s"]
