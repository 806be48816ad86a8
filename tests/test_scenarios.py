"""The simulator through the paper's estimator: each scenario does what its name says."""

import itertools
import math

import pytest

from bridge.sources.sim import SCENARIOS, TOUR, SimSource
from tests.helpers import onsets, run_sim, travel_m

WALK_S = 8.0


def test_standing_stays_put():
    frames = run_sim("stand", 10.0)
    last = frames[-1]
    assert travel_m(last) < 0.02
    assert abs(last.heading_deg) < 1.0
    assert all(f.contact_r and f.contact_l for f in frames)
    # the waist sways a little but stays over the feet
    assert max(abs(f.waist.position[0]) for f in frames) < 0.05


def test_stepping_in_place_steps_without_going_anywhere():
    frames = run_sim("step", WALK_S)
    assert onsets([f.contact_r for f in frames]) >= 4
    assert onsets([f.contact_l for f in frames]) >= 4
    assert travel_m(frames[-1]) < 0.3
    assert max(f.rfoot.position[1] for f in frames) > 0.05   # the feet lift


@pytest.mark.parametrize(("scenario", "axis", "sign"), [
    ("walk_forward", 2, +1), ("walk_backward", 2, -1),
    ("walk_right", 0, +1), ("walk_left", 0, -1),
])
def test_walking_goes_where_the_user_leans(scenario, axis, sign):
    last = run_sim(scenario, WALK_S)[-1]
    moved = last.travel.position[axis] * sign
    other = last.travel.position[2 - axis]
    assert moved > 1.5, f"{scenario}: travelled {moved:.2f} m along its direction"
    assert abs(other) < 0.3 * moved
    assert abs(last.heading_deg) < 10.0
    assert last.waist.position[axis] * sign > 1.5


@pytest.mark.parametrize(("scenario", "sign"), [("turn_right", +1), ("turn_left", -1)])
def test_turning_turns_the_right_way(scenario, sign):
    # the paper's mode: the default one turns only after a walk calibration (test_first_run)
    frames = run_sim(scenario, WALK_S, mode="paper")
    last = frames[-1]
    assert last.heading_deg * sign > 60.0
    assert travel_m(last) < 0.3
    # the heading only ever moves the asked way (allowing for noise)
    worst = min(sign * (b.heading_deg - a.heading_deg) for a, b in itertools.pairwise(frames))
    assert worst > -2.0


def test_the_tour_plays_every_scenario_and_ends():
    src = SimSource("tour", paced=False)
    seen = []
    while (f := src.read()) is not None:
        if not seen or seen[-1] != src.current_activity:
            seen.append(src.current_activity)
    assert src.finished
    assert set(seen) == {name for name, _ in TOUR}
    assert set(SCENARIOS) - {"tour"} <= set(seen)
    assert f is None and src.frames_read == round(sum(d for _, d in TOUR) * 100)


def test_same_seed_same_loads_other_seed_other_noise():
    a = SimSource("step", seconds=1.0, paced=False, seed=4)
    b = SimSource("step", seconds=1.0, paced=False, seed=4)
    c = SimSource("step", seconds=1.0, paced=False, seed=5)
    fa, fb, fc = a.read(), b.read(), c.read()
    assert fa == fb and fa.values != fc.values


def test_raw_count_mode_encodes_the_same_loads():
    kg = SimSource("stand", seconds=0.5, paced=False, seed=2)
    counts = SimSource("stand", seconds=0.5, paced=False, seed=2, units="counts")
    f_kg, f_counts = kg.read(), counts.read()
    dev = counts.device
    decoded = [(c - o) / s for c, o, s in
               zip(f_counts.values, dev.offset_counts, dev.counts_per_kg, strict=True)]
    assert all(math.isclose(d, k, abs_tol=1e-3) for d, k in zip(decoded, f_kg.values, strict=True))
