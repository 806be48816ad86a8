"""The improved estimator (issue 8): no turning by itself on real and simulated walking, real
turns in both directions, the paper's contact detection, and the gait profile it learns from the
calibration's stepping in place."""

from __future__ import annotations

import json

import pytest

from bridge.calibration.capture import STEP_WALK, CalibrationCapture, sim_activity
from bridge.calibration.model import Calibration, GaitProfile, load_calibration, save_calibration
from bridge.errors import CalibrationError
from bridge.estimator import create_estimator
from bridge.estimator.filters import LowPass2
from bridge.estimator.stance import BINS, StancePattern
from bridge.evaluation import REALISTIC, SUITE, calibrate_sim, run_case, run_record
from bridge.sources.sim import SimSource


@pytest.fixture(scope="module")
def suite():
    cases = {c.name: c for c in SUITE}
    return {(name, mode): run_case(case, mode) for name, case in cases.items()
            for mode in ("paper", "improved")}


def test_walking_straight_does_not_turn_the_avatar(suite):
    for name in ("straight walk 30 s", "backward, wobbling heel", "start-stop forward"):
        paper, improved = suite[(name, "paper")], suite[(name, "improved")]
        assert abs(paper.false_turn_deg) > 15.0, name            # the baseline does turn
        assert abs(improved.false_turn_deg) <= 3.0, name          # issue 8: <= 3 deg


def test_a_deliberate_twist_turns_both_ways_at_least_as_far_as_paper(suite):
    right = suite[("turn right", "improved")]
    left = suite[("turn left", "improved")]
    assert right.turn_deg >= suite[("turn right", "paper")].turn_deg
    assert left.turn_deg <= suite[("turn left", "paper")].turn_deg
    assert abs(right.turn_deg + left.turn_deg) < 0.25 * right.turn_deg   # no side is favoured
    assert right.turn_first_s <= suite[("turn right", "paper")].turn_first_s


def test_contact_detection_is_the_papers(suite):
    for c in SUITE:
        p, i = suite[(c.name, "paper")], suite[(c.name, "improved")]
        assert i.contact_agreement >= p.contact_agreement and i.step_error == p.step_error


def test_real_walking_turns_far_less_than_in_paper_mode(gaitpdb_dir):
    for path in sorted(gaitpdb_dir.glob("*_??.txt")):
        paper, improved = run_record(path, "paper"), run_record(path, "improved")
        assert abs(paper.false_turn) > 100.0, path.name
        assert abs(improved.false_turn) < 0.2 * abs(paper.false_turn), path.name
        assert improved.contact_agreement == paper.contact_agreement


def test_stepping_in_place_stays_in_place(suite):
    paper = suite[("stepping in place 20 s", "paper")]
    improved = suite[("stepping in place 20 s", "improved")]
    assert paper.creep_m > 1.0            # the roll-over sweep walks the paper's avatar
    assert improved.creep_m <= 0.03


def test_a_stop_leaves_no_travel_and_the_start_is_forward(suite):
    for name in ("start-stop forward", "start-stop left"):
        r = suite[(name, "improved")]
        assert r.stop_overrun_m <= 0.03 and r.creep_m <= 0.01
        assert r.start_lag_s is not None and r.start_lag_s <= 0.15
        assert r.start_lag_s < suite[(name, "paper")].start_lag_s


def test_the_pattern_learns_a_stance_and_keeps_a_turn_out_of_it():
    pat = StancePattern(rate_per_step=0.5, stance_s=0.5)
    for step in range(6):
        t0 = step * 1.0
        pat.landed(t0)
        for k in range(50):
            pat.observe(t0 + k * 0.01, (-0.04 + 0.001 * k, 0.1, -0.5 + 0.02 * k))
        pat.lifted(t0 + 0.5)
    assert pat.steps_learned == 6
    per_bin = 50 / BINS          # frames of the 0.5 s stance in each slice
    first, last = (per_bin - 1) / 2, 50 - (per_bin + 1) / 2     # their mean frame index
    assert pat.table[0][0] == pytest.approx(-0.04 + 0.001 * first, abs=0.003)
    assert pat.table[BINS - 1][2] == pytest.approx(-0.5 + 0.02 * last, abs=0.03)
    before = [row[0] for row in pat.table]
    pat.landed(10.0)
    for k in range(50):       # the same stance with a twist of +0.03 on top
        pat.observe(10.0 + k * 0.01, (-0.04 + 0.001 * k + 0.03, 0.1, -0.5 + 0.02 * k))
    assert pat.stance_twist_residual() == pytest.approx(0.03, abs=0.004)
    pat.lifted(10.5, twist_turn=0.03)
    assert [row[0] for row in pat.table] == pytest.approx(before, abs=0.003)


def test_the_low_pass_does_not_depend_on_the_sample_rate():
    out = {}
    for hz in (80, 100):
        lp = LowPass2(0.05)
        lp.update(0.0, 0.0)
        n = int(0.2 * hz)
        for k in range(1, n + 1):
            v = lp.update(1.0, k / hz)
        out[hz] = v
    assert 0.85 < out[80] < 0.95 and out[80] == pytest.approx(out[100], abs=0.01)


def test_calibration_with_walk_stores_the_gait_and_the_estimator_uses_it(tmp_path):
    cal = calibrate_sim(REALISTIC)
    assert cal.gait is not None and min(cal.gait.steps) >= 6
    right, left = cal.gait.pattern
    # the simulated user's roll-over: opposite diagonal loading on the two feet
    assert sum(r[0] for r in right) < 0 < sum(r[0] for r in left)
    path = save_calibration(cal, tmp_path / "cal.json")
    again = load_calibration(path)
    assert again.gait == cal.gait
    est = create_estimator(again, "improved")
    assert est.gait_profile() is not None      # seeded: no learning phase


def test_the_walk_step_fails_clearly_when_the_user_does_not_step():
    src = SimSource("stand", script=[("stand", None)], paced=False)
    cap = CalibrationCapture(countdown_s=0.5, walk=True)
    while not (cap.done or cap.failed):
        # the simulated user stands still where they are asked to step
        src.set_activity("stand" if cap.step == STEP_WALK else sim_activity(cap.step))
        f = src.read()
        cap.feed(f.values, f.t_s)
    assert cap.failed and cap.step == STEP_WALK
    assert "steps per foot were seen" in cap.status.message
    assert cap.result is None


def test_a_bad_gait_section_names_the_field(tmp_path):
    cal = calibrate_sim(REALISTIC)
    d = cal.to_json_dict()
    d["gait"]["pattern_left"][3] = [0.9, 0.0, 0.0]
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    with pytest.raises(CalibrationError, match=r"gait\.pattern_left\[3\]"):
        load_calibration(p)
    d["gait"] = {"stance_s": [0.6, 0.6]}
    p.write_text(json.dumps(d))
    with pytest.raises(CalibrationError, match=r"gait\.steps: missing"):
        load_calibration(p)


def test_without_a_gait_the_improved_mode_learns_before_it_turns():
    cal = Calibration.from_standing(calibrate_sim(REALISTIC).standing_kg)
    est = create_estimator(cal, "improved")
    src = SimSource("turn_right", seconds=2.0, paced=False, realism=REALISTIC)
    headings = []
    while (f := src.read()) is not None:
        headings.append(est.step(f.values, f.t_s).heading_deg)
    assert headings[-1] == 0.0      # two seconds of steps: still learning the user's roll-over
    assert isinstance(est.gait_profile(), GaitProfile)
