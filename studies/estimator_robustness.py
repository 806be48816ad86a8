"""Report (not a test): issue 8's simulated metrics over several simulated users, not just the
suite's one, and with extra realism switched on.

    python studies/estimator_robustness.py [--mode improved] [--seeds 6]
        [--wobble 0.05] [--drift 0.1]

Each seed is another user: its own sensor noise, wobble phases and, alternately, an asymmetry
of +0.3 or -0.3. Each user first calibrates (``calibrate --walk``, simulated). Then it
starts and stops walking forward, left and backward (4 s each), steps in place for 20 s,
and turns right and left (6 s each). Printed per metric: the worst value and every value.
"""

from __future__ import annotations

import argparse
import math

from bridge.estimator import MODES
from bridge.offline.evaluation import calibrate_sim, heading_change, start_lag_s, stop_overrun_m
from bridge.offline.replay import estimate_rows
from bridge.sources.sim import LEAD_IN_S, SimSource
from bridge.sources.sim_model import Realism

WALKS = (("walk_forward", (0.0, 1.0)), ("walk_left", (-1.0, 0.0)),
         ("walk_backward", (0.0, -1.0)))


def _frames(script, realism, seed, cal, mode):
    src = SimSource("x", script=script, paced=False, realism=realism, seed=seed)
    rows = []
    while (f := src.read()) is not None:
        rows.append((f.t_s, f.values))
    return list(estimate_rows(rows, calibration=cal, mode=mode))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", choices=MODES, default="improved")
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--wobble", type=float, default=0.0)
    ap.add_argument("--drift", type=float, default=0.0, help="kg per minute per cell")
    args = ap.parse_args()
    out: dict[str, list[float]] = {k: [] for k in (
        "start lag s", "stop overrun m", "in-place travel m", "false turn deg",
        "turn right deg", "turn left deg")}
    for seed in range(2, 2 + args.seeds):
        real = Realism(rollover=1.0, asymmetry=-0.3 if seed % 2 else 0.3, wobble=args.wobble,
                       drift_kg_per_min=args.drift)
        cal = calibrate_sim(real, seed)
        for activity, direction in WALKS:
            fr = _frames([("stand", LEAD_IN_S), (activity, 4.0), ("stand", 4.0)], real, seed,
                         cal, args.mode)
            out["start lag s"].append(start_lag_s(fr, LEAD_IN_S, direction) or math.inf)
            out["stop overrun m"].append(stop_overrun_m(fr, LEAD_IN_S + 4.0))
            out["false turn deg"].append(heading_change(fr, LEAD_IN_S, LEAD_IN_S + 8.0))
        fr = _frames([("stand", LEAD_IN_S), ("step", 20.0)], real, seed, cal, args.mode)
        p = fr[-1].travel.position
        out["in-place travel m"].append(math.hypot(p[0], p[2]))
        for activity in ("turn_right", "turn_left"):
            fr = _frames([("stand", LEAD_IN_S), (activity, 6.0), ("stand", 2.0)], real, seed,
                         cal, args.mode)
            out[activity.replace("_", " ") + " deg"].append(
                heading_change(fr, LEAD_IN_S, LEAD_IN_S + 8.0))
    print(f"mode {args.mode}, {args.seeds} users, wobble {args.wobble}, drift {args.drift} "
          "kg/min")
    for name, values in out.items():
        worst = max(values, key=abs) if "turn " not in name or "false" in name else min(
            values, key=abs)
        print(f"{name:18s} worst {worst:8.2f}   " + " ".join(f"{v:.2f}" for v in values))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
