"""The improved estimator (issues 8 and 16): no turning by itself on real and simulated walking,
nor from a loose heel or a toe pressing sideways; real turns in both directions; stepping in
place stays in place; the body-weight contact; the pair readings; the walk calibration."""

from __future__ import annotations

import dataclasses
import itertools
import json

import numpy as np
import pytest

from bridge.calibration.capture import CalibrationCapture
from bridge.calibration.steps import STEP_WALK
from bridge.core.calibration import Calibration, load_calibration, save_calibration
from bridge.core.errors import CalibrationError
from bridge.estimator import create_estimator
from bridge.estimator.filters import LowPass2
from bridge.estimator.improved import ImprovedEstimator
from bridge.estimator.improved_params import ImprovedParams, population_prior
from bridge.estimator.stance import StanceMean, minmod, pair_lean, pair_signals, pair_twist
from bridge.offline.evaluation import REALISTIC, SUITE, calibrate_sim, run_case, run_record
from bridge.offline.evaluation.heldout import max_turn_deg, user_cases
from bridge.offline.evaluation.suite import stop_overrun_m
from bridge.offline.loadgen import Act, Disturbance, LoadGenerator, draw_user
from bridge.offline.replay import estimate_rows
from bridge.sources.sim import SimSource, calibration_activity


@pytest.fixture(scope="module")
def suite():
    cases = {c.name: c for c in SUITE}
    return {(name, mode): run_case(case, mode) for name, case in cases.items()
            for mode in ("paper", "improved")}


# -- the pair readings ---------------------------------------------------------------------
def _foot(toe_right, heel_right, heel_left, toe_left):
    return [toe_right, heel_right, heel_left, toe_left]


def test_pairs_tell_a_twist_from_a_loose_heel_and_from_a_lean():
    still = pair_signals(_foot(5.0, 5.0, 5.0, 5.0))
    twisted = pair_signals(_foot(6.0, 4.0, 6.0, 4.0))    # toe pushed right, heel left
    heel_only = pair_signals(_foot(5.0, 4.0, 6.0, 5.0))  # the heel pair rocks, toes unchanged
    leaning = pair_signals(_foot(6.0, 6.0, 4.0, 4.0))    # both pairs shift right
    assert still is not None and twisted is not None and heel_only and leaning
    d = [(s[0] - still[0], s[1] - still[1]) for s in (twisted, heel_only, leaning)]
    assert pair_twist(*d[0]) == pytest.approx(0.1)       # a right twist reads as + d/F
    assert pair_twist(*d[1]) == 0.0                       # a loose heel is no twist
    assert pair_twist(*d[2]) == 0.0                       # nor is a lean
    assert pair_lean(*d[2]) == pytest.approx(0.2) and pair_lean(*d[0]) == 0.0
    assert minmod(0.02, 0.03) == 0.02 and minmod(-0.02, 0.03) == 0.0
    # a pair that carries almost nothing says nothing about its balance
    assert pair_signals(_foot(0.1, 5.0, 5.0, 0.1))[3] is False


def test_a_stance_reads_like_the_standing_baseline_of_the_same_loads():
    m = StanceMean()
    for cells in ([8.0, 2.0, 1.0, 4.0], [2.0, 9.0, 7.0, 1.0], [5.0, 5.0, 5.0, 5.0]):
        m.add(cells, 0.01)
    mean = np.mean([[8.0, 2.0, 1.0, 4.0], [2.0, 9.0, 7.0, 1.0], [5.0, 5.0, 5.0, 5.0]], axis=0)
    assert m.close() == pytest.approx(pair_signals(mean)[:3])
    assert m.last is not None and m.mean() is None       # closed: the next stance starts


# -- the project's own simulator ------------------------------------------------------------
def test_walking_straight_does_not_turn_the_avatar(suite):
    for name in ("straight walk 30 s", "backward, wobbling heel", "start-stop forward"):
        paper, improved = suite[(name, "paper")], suite[(name, "improved")]
        assert abs(paper.false_turn_deg) > 15.0, name            # the baseline does turn
        assert abs(improved.false_turn_deg) <= 3.0, name


def test_a_deliberate_twist_turns_both_ways_alike(suite):
    right = suite[("turn right", "improved")]
    left = suite[("turn left", "improved")]
    # 0.79 since the walk comes before the twists (issue 30): 76.4 deg against 96.9
    assert right.turn_deg >= 0.75 * suite[("turn right", "paper")].turn_deg
    assert right.turn_deg > 60.0 and left.turn_deg < -60.0
    assert abs(right.turn_deg + left.turn_deg) < 0.25 * right.turn_deg   # no side is favoured
    # 2.04 s since the walk comes before the twists (issue 30); 2.54 s since a swing turns
    # only while the support foot's twist holds: this simulator's twist shows on the support
    # foot early in its stance and fades towards its toe-off, which ends the second step's turn
    # (docs/algorithm.md, "Letting go within a step")
    assert right.turn_first_s is not None and right.turn_first_s <= 2.6


def test_contact_is_the_foot_against_the_body_weight(suite):
    for c in SUITE:
        p, i = suite[(c.name, "paper")], suite[(c.name, "improved")]
        assert i.contact_agreement >= p.contact_agreement and i.step_error == 0, c.name


def test_stepping_in_place_stays_in_place(suite):
    paper = suite[("stepping in place 20 s", "paper")]
    improved = suite[("stepping in place 20 s", "improved")]
    assert paper.creep_m > 1.0            # the roll-over sweep walks the paper's avatar
    assert improved.creep_m <= 0.03


def test_a_stop_leaves_no_travel_and_the_start_goes_the_way_of_the_lean(suite):
    for name in ("start-stop forward", "start-stop left"):
        r = suite[(name, "improved")]
        assert r.stop_overrun_m <= 0.03 and r.creep_m <= 0.01
        # the lean is read over whole stances: a start takes about one step
        assert r.start_lag_s is not None and r.start_lag_s <= 0.8


def _travel_z(case_name: str, mode: str) -> list[float]:
    case = next(c for c in SUITE if c.name == case_name)
    src = SimSource(case.name, script=list(case.script), paced=False, realism=case.realism)
    rows = []
    while (f := src.read()) is not None:
        rows.append((f.t_s, f.values))
    frames = estimate_rows(rows, calibration=calibrate_sim(case.realism), mode=mode)
    return [fr.travel.position[2] for fr in frames if fr.t_s >= case.intent[0]]


def test_a_first_step_that_lands_on_its_heel_does_not_start_backward():
    # The first simulator's support foot rolls onto its heel as it takes the weight, the other
    # foot onto its toe: the feet disagree, so the first step waits instead of going back.
    assert min(_travel_z("start-stop forward", "improved")) > -0.03


@pytest.mark.parametrize("seed", [2, 4, 6, 12])
def test_the_first_step_follows_the_lean_the_user_stood_with(seed):
    # The second generator's users whose lean is still building at the first lift-off (2, 12)
    # or leans diagonally, past neither axis' level alone (4, 6): the first 10 cm of travel
    # the way they lean come within a frame or two of the first lift-off, as in the paper.
    from bridge.offline.evaluation.heldout import STAND_S, first_liftoff_s
    from bridge.offline.evaluation.suite import start_lag_s

    user = draw_user(seed)
    lean = {2: (-0.18, 0.33), 4: (0.27, -0.22), 6: (-0.26, -0.17), 12: (0.15, 0.29)}[seed]
    n = float(np.hypot(*lean))
    rows = LoadGenerator(user).run([Act(STAND_S), Act(3.0, True, lean), Act(2.0)])
    lift = first_liftoff_s(rows, STAND_S, user.mass_kg)
    frames = list(estimate_rows(rows, mode="improved"))
    lag = start_lag_s(frames, STAND_S, (lean[0] / n, lean[1] / n))
    assert lag is not None and lag - lift <= 0.06, (seed, lag, lift)


# -- real walks and the second load generator ------------------------------------------------
def test_real_walking_does_not_turn(gaitpdb_dir):
    for path in sorted(gaitpdb_dir.glob("*_??.txt")):
        paper, improved = run_record(path, "paper"), run_record(path, "improved")
        assert abs(paper.false_turn) > 100.0, path.name
        assert abs(improved.false_turn) < 10.0, path.name
        assert improved.contact_agreement > paper.contact_agreement, path.name


def test_a_loose_heel_or_a_toe_pressing_sideways_turns_no_one():
    for seed in (2, 7):
        user = draw_user(seed)
        for dist, lean in ((Disturbance("heel", 0.18, 5.0, True), -0.35),
                           (Disturbance("heel", 0.18, 5.0, False), -0.35),
                           (Disturbance("toe", 0.18, 7.0, False), 0.35)):
            rows = LoadGenerator(user, (dist,)).run([Act(2.5), Act(12.0, True, (0.0, lean))])
            paper = max_turn_deg(list(estimate_rows(rows, mode="paper")), 2.5)
            improved = max_turn_deg(list(estimate_rows(rows, mode="improved")), 2.5)
            assert paper > 15.0, (seed, dist)     # the paper turns (its 4.4 failure)
            assert improved <= 3.0, (seed, dist)


def test_an_uncalibrated_user_turns_with_a_twist_while_stepping():
    user = draw_user(6)
    for sign in (1.0, -1.0):
        rows = LoadGenerator(user).run([Act(2.5), Act(2.0, True),
                                        Act(6.0, True, twist=sign * 0.09)])
        # without a walk calibration a user's run does not turn (issue 30); the prior's
        # levels still find the twist, which is what this measures
        frames = list(estimate_rows(rows, factory=_prior_only()))
        assert sign * frames[-1].heading_deg > 30.0
        assert list(estimate_rows(rows, mode="improved"))[-1].heading_deg == 0.0


def _prior_only(**kw):
    """The improved mode turning on the population prior's levels without a walk calibration
    (``turn_without_walk``: issue 16's research; no front end sets it)."""
    p = ImprovedParams(turn_without_walk=True, **kw)
    return lambda cal, params: ImprovedEstimator(cal, params, p)


def test_a_gentle_twist_is_found_as_a_change_from_the_recent_stances():
    # Two slow steppers whose feet sit far off any neutral a few steps can teach: the reading
    # against the neutral misses a gentle twist, its change from each foot's stances before it
    # does not (docs/algorithm.md, "turn as a change")
    level_only = ImprovedParams(change_on=9.0, change_off=8.0, turn_without_walk=True)
    for seed in (9, 18):
        user = draw_user(seed)
        for sign in (1.0, -1.0):
            rows = LoadGenerator(user).run([Act(2.5), Act(2.0, True),
                                            Act(6.0, True, twist=sign * 0.045)])
            found = list(estimate_rows(rows, factory=_prior_only()))
            missed = list(estimate_rows(rows, factory=lambda cal, params: ImprovedEstimator(
                cal, params, level_only)))
            # found: its first 10 deg, as evaluate's twist row counts a twist found
            assert sign * found[-1].heading_deg > 10.0, (seed, sign)
            # missed: at most one step (seed 18 right, 10.4 deg since a landed step's turn is
            # the heading's at once; 5.2 on the mean of the feet before: "Letting go within a
            # step"), against 17.0 found
            assert abs(missed[-1].heading_deg) < 11.0, (seed, sign)
            assert abs(missed[-1].heading_deg) < 0.7 * abs(found[-1].heading_deg), (seed, sign)


@pytest.mark.parametrize("seed", [3, 12, 17])
def test_a_twist_let_go_stops_the_turn_and_does_not_turn_back(seed):
    # A twist from the first step on, let go, then stepping on. The stances under the twist are
    # not how the user walks straight: reading the let-go as a change from them turned users 3
    # and 12 back by 101 and 179 deg from 1 s after it (issue 16's twist_let_go row). User 17's
    # twist was never found (part of it hidden on one foot): its let-go turned it 18 deg back
    # while only what both feet's stances agreed on counted as their twist.
    from bridge.offline.evaluation.heldout import LET_GO_SETTLE_S, STAND_S

    user = draw_user(seed)
    twist = 0.07 if seed % 2 else -0.07
    rows = LoadGenerator(user).run([Act(STAND_S), Act(6.0, True, twist=twist),
                                    Act(2.5, True)])
    frames = list(estimate_rows(rows, mode="improved"))
    assert max_turn_deg(frames, STAND_S + 6.0 + LET_GO_SETTLE_S) <= 3.0


# -- the prior and the walk calibration --------------------------------------------------------
def test_the_prior_was_fitted_on_the_tune_fold_only():
    from bridge.offline.evaluation.folds import records

    prior = population_prior()
    assert 0 < prior.twist_off < prior.twist_on < 0.05
    assert 0 < prior.side_off < prior.side_on < 0.5
    # a change from the recent stances is read finer than the reading against the neutral
    assert 0 < prior.change_off < prior.change_on < prior.twist_on
    data = records()
    if not data["tune"]:
        pytest.skip("../shared/data is absent")
    assert sorted(prior.fitted_on) == sorted(p.stem for p in data["tune"])
    assert not set(prior.fitted_on) & {p.stem for p in data["report"]}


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


def test_calibration_with_walk_stores_the_walking_neutral_and_sharpens_the_turn(tmp_path):
    cal = calibrate_sim(REALISTIC)
    assert cal.gait is not None and cal.gait.signals == 2 and min(cal.gait.steps) >= 6
    (right,), (left,) = cal.gait.pattern
    # the simulated roll-over: a twist-like diagonal of opposite sign on the two feet
    assert right[0] - right[1] < 0 < left[0] - left[1]
    path = save_calibration(cal, tmp_path / "cal.json")
    again = load_calibration(path)
    assert again.gait == cal.gait
    est = create_estimator(again, "improved")
    plain = create_estimator(Calibration.from_standing(cal.standing_kg), "improved")
    assert isinstance(est, ImprovedEstimator) and isinstance(plain, ImprovedEstimator)
    assert est.gait_profile() is not None      # seeded: the user's own neutral from the start
    # the user's own (quieter) gait sets the level (the estimator's read-out, observe())
    assert est.observe()["twist_levels"][0] < plain.observe()["twist_levels"][0]


def test_the_walk_step_fails_clearly_when_the_user_does_not_step():
    src = SimSource("stand", script=[("stand", None)], paced=False)
    cap = CalibrationCapture(countdown_s=0.5, walk=True)
    while not (cap.done or cap.failed):
        # the simulated user stands still where they are asked to step
        src.set_activity("stand" if cap.step == STEP_WALK else calibration_activity(cap.step))
        f = src.read()
        cap.feed(f.values, f.t_s)
    assert cap.failed and cap.step == STEP_WALK
    assert "steps per foot were seen" in cap.status.message
    assert cap.result is None


def test_a_bad_gait_section_names_the_field(tmp_path):
    cal = calibrate_sim(REALISTIC)
    d = cal.to_json_dict()
    d["gait"]["pattern_left"][0] = [0.9, 9.0, 0.0]
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    with pytest.raises(CalibrationError, match=r"gait\.pattern_left\[0\]"):
        load_calibration(p)
    d["gait"]["pattern_left"] = [[0.0, 0.0, 0.0]] * 4
    p.write_text(json.dumps(d))
    with pytest.raises(CalibrationError, match=r"gait\.pattern_left: expected 1 row"):
        load_calibration(p)
    d["gait"] = {"stance_s": [0.6, 0.6]}
    p.write_text(json.dumps(d))
    with pytest.raises(CalibrationError, match=r"gait\.steps: missing"):
        load_calibration(p)


def test_an_issue_8_gait_still_loads_and_is_not_used(tmp_path):
    cal = calibrate_sim(REALISTIC)
    d = cal.to_json_dict()
    d["gait"] = {"stance_s": [0.6, 0.6], "steps": [8, 8], "twist_noise": 0.004,
                 "pattern_right": [[-0.01, 0.1, -0.4]] * 4,
                 "pattern_left": [[0.01, -0.1, -0.4]] * 4}
    p = tmp_path / "old.json"
    p.write_text(json.dumps(d))
    old = load_calibration(p)
    assert old.gait is not None and old.gait.signals == 1
    est = create_estimator(old, "improved")
    assert isinstance(est, ImprovedEstimator) and est.gait_profile() is None


def _sim_rows(case_name: str) -> tuple[list, object]:
    case = next(c for c in SUITE if c.name == case_name)
    src = SimSource(case.name, script=list(case.script), paced=False, realism=case.realism)
    rows = []
    while (f := src.read()) is not None:
        rows.append((f.t_s, f.values))
    return rows, case


def _heading_rate(frames, t0: float, t1: float) -> float:
    h = {round(f.t_s, 2): f.heading_deg for f in frames}
    return (h[round(t1, 2)] - h[round(t0, 2)]) / (t1 - t0)


def test_the_top_speed_caps_how_fast_a_twist_turns():
    # [improved] max_turn_deg_s: a step turns at most the top speed times the step period
    rows, case = _sim_rows("turn right")
    cal = calibrate_sim(case.realism)
    t0, t1 = case.turn
    rates = {}
    for top in (8.0, None):
        improved = ImprovedParams() if top is None else ImprovedParams(max_turn_deg_s=top)
        frames = list(estimate_rows(rows, calibration=cal, factory=lambda c, p, i=improved:
                                    ImprovedEstimator(c, p, i)))
        rates[top] = _heading_rate(frames, t0 + 2.0, t1)
    assert 0.0 < rates[8.0] <= 8.0 * 1.05        # the step period is measured, hence 5 %
    assert rates[None] > 2.0 * rates[8.0]        # the default top speed does not bind here
    with pytest.raises(ValueError, match="max_turn_deg_s"):
        ImprovedParams(max_turn_deg_s=0.0)


def test_a_twist_let_go_stops_within_the_step_it_was_let_go_in():
    # the second load generator's user 2 (a slow release: its loads follow in 0.146 s), walk
    # calibrated as a first run is; a full twist held 9 s while stepping, then let go
    case = user_cases(2)
    user, twist = case.user, case.twist
    walk = LoadGenerator(user).run([Act(2.5), Act(12.0, True), Act(1.5)])
    made: list[ImprovedEstimator] = []
    list(estimate_rows(walk, factory=lambda c, p: made.append(
        ImprovedEstimator(c, p, walk_calibration=True)) or made[-1]))
    cal = dataclasses.replace(made[0].calibration, gait=made[0].gait_profile())
    rows = LoadGenerator(user).run([Act(2.5), Act(2.0, True), Act(9.0, True, twist=twist),
                                    Act(4.0, True)])
    let_go = 2.5 + 2.0 + 9.0
    stride = 1.0 / user.stride_hz
    turns = {}
    for share in (0.5, 0.0):
        improved = ImprovedParams(let_go_share=share)
        frames = list(estimate_rows(rows, calibration=cal, factory=lambda c, p, i=improved:
                                    ImprovedEstimator(c, p, i)))
        per_stride = abs(_heading_rate(frames, let_go - 5.0, let_go - 1.0)) * stride
        turns[share] = max_turn_deg(frames, let_go)
        # the turn after the let-go is the step in flight, less than half a stride's turn
        assert per_stride > 40.0 and turns[share] < 0.5 * per_stride, (share, turns, per_stride)
    # reading the support foot's twist against its level in the turn ends it sooner
    assert turns[0.5] < turns[0.0]


def test_a_lean_that_ends_stops_the_avatar_within_a_step():
    # the second load generator's user 7, walk calibrated: its loads follow a lean in 0.147 s,
    # and at its lean (0.41 half-foot) a step moves the feet's midpoint about 0.36 m
    case = user_cases(7)
    user, lean = case.user, -case.runs["common"][0][1].lean[1]
    walk = LoadGenerator(user).run([Act(2.5), Act(12.0, True), Act(1.5)])
    made: list[ImprovedEstimator] = []
    list(estimate_rows(walk, factory=lambda c, p: made.append(
        ImprovedEstimator(c, p, walk_calibration=True)) or made[-1]))
    cal = dataclasses.replace(made[0].calibration, gait=made[0].gait_profile())
    rows = LoadGenerator(user).run([Act(2.5), Act(4.0, True, (0.0, lean)), Act(6.0, True)])
    end = 2.5 + 4.0
    after = {}
    for speed in (ImprovedParams().swing_speed_m_s, 1000.0):
        improved = ImprovedParams(swing_speed_m_s=speed)
        frames = list(estimate_rows(rows, calibration=cal, factory=lambda c, p, i=improved:
                                    ImprovedEstimator(c, p, i)))
        z = {round(f.t_s, 2): f.travel.position[2] for f in frames}
        lifts = sum(1 for a, b in itertools.pairwise(frames)
                    if end - 2.0 <= b.t_s < end and ((a.contact_r and not b.contact_r)
                                                     or (a.contact_l and not b.contact_l)))
        step = (z[end] - z[round(end - 2.0, 2)]) / lifts      # the midpoint's travel a step
        after[speed] = stop_overrun_m(frames, end)
        assert step > 0.25, (speed, step)
    # the step lifting as the lean ends stops growing once the support foot no longer leans
    assert after[ImprovedParams().swing_speed_m_s] < step, after
    # a step set whole at its lift-off walks on for more than a step (0.43 m against 0.16)
    assert after[1000.0] > step, after
