"""Issue 30: the first run a user meets. The default estimator is the improved one, the
calibration teaches it the user's walk (stand, walk, twists), it never turns the avatar without
that walk, the simulated slippers go through the same flow, and a replay reproduces the live
run with the estimator the recording carries."""

import itertools
import json
import os
import re
import subprocess
import sys

import pytest

from bridge.calibration.capture import WALK_MIN_STEPS, CalibrationCapture
from bridge.calibration.steps import STEP_STAND, STEP_TWIST_LEFT, STEP_TWIST_RIGHT, STEP_WALK
from bridge.config import defaults
from bridge.core.calibration import Calibration
from bridge.estimator import DEFAULT_MODE
from bridge.offline.replay import estimate_rows
from bridge.sources.sim import TOUR, SimSource, calibration_activity

BRIDGE = [sys.executable, "-m", "bridge"]
QUIET = ["--no-vrchat", "--no-oscquery", "--no-openvr"]


def run(*args, timeout=120):
    return subprocess.run([*BRIDGE, *args], capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ, SLIPPER_BRIDGE_UI_LANGUAGE="en"))


def sim_rows(scenario, **kw):
    src = SimSource(scenario, paced=False, **kw)
    rows = []
    while (f := src.read()) is not None:
        rows.append((f.t_s, f.values))
    return src, rows


def heading_at_end(rows, calibration, mode=DEFAULT_MODE):
    return list(estimate_rows(rows, calibration, mode))[-1].heading_deg


def test_improved_is_the_default_everywhere():
    assert DEFAULT_MODE == "improved"
    assert defaults().estimator.mode == "improved"
    r = run("replay", "--help")
    assert "default improved" in " ".join(r.stdout.split())


def test_the_walk_is_a_step_after_standing_and_before_the_twists():
    cap = CalibrationCapture()
    assert cap.steps == [STEP_STAND, STEP_WALK, STEP_TWIST_RIGHT, STEP_TWIST_LEFT]
    assert CalibrationCapture(walk=False).steps == [STEP_STAND, STEP_TWIST_RIGHT,
                                                    STEP_TWIST_LEFT]


def _capture(source, cap, skip_walk=False):
    """Feed ``cap`` from a simulated user who does each step (or stands through the walk)."""
    seen = []
    while not (cap.done or cap.failed):
        step = cap.step
        source.set_activity("stand" if skip_walk and step == STEP_WALK
                            else calibration_activity(step))
        f = source.read()
        st = cap.feed(f.values, f.t_s)
        if st.strides is not None:
            seen.append(st.strides[0])
    return seen


def test_the_walk_counts_its_steps_as_they_come_and_stores_the_gait():
    src = SimSource("stand", paced=False, seed=4)
    cap = CalibrationCapture(countdown_s=0.5)
    seen = _capture(src, cap)
    assert cap.done and cap.result is not None and cap.result.gait is not None
    # the progress counts up while the user walks, past the steps needed
    assert seen[0] == 0 and max(seen) >= WALK_MIN_STEPS
    assert all(b >= a for a, b in itertools.pairwise(seen))
    # the gait counts the steps it learned from, the one the learner starts with included
    assert min(cap.result.gait.steps) == max(seen) + 1
    # the twists after the walk are the user's, not the defaults
    assert cap.result.twist_right_kg[0] > 0 > cap.result.twist_left_kg[0]


def test_too_few_steps_fail_the_walk_with_one_line_and_a_retry_repeats_it():
    src = SimSource("stand", paced=False, seed=5)
    cap = CalibrationCapture(countdown_s=0.5)
    _capture(src, cap, skip_walk=True)
    assert cap.failed and cap.step == STEP_WALK
    msg = cap.status.message
    assert "\n" not in msg and "clean steps per foot" in msg and "retry" in msg
    cap.retry()
    _capture(src, cap)
    assert cap.done and cap.result.gait is not None


def test_without_a_walk_calibration_the_improved_mode_never_turns():
    """A twist, walking and the whole tour: the avatar's heading stays at 0 deg without a walk
    calibration, and turns both ways with one."""
    src, twist = sim_rows("turn_right", seconds=6, seed=2)
    walked = src.first_run_calibration()
    assert walked is not None and walked.gait is not None
    standing_only = Calibration(walked.standing_kg, walked.twist_right_kg, walked.twist_left_kg)
    assert heading_at_end(twist, standing_only) == 0.0
    assert heading_at_end(twist, walked) > 20.0
    _src, tour = sim_rows("tour", seed=3)
    frames = list(estimate_rows(tour, standing_only))
    assert max(abs(f.heading_deg) for f in frames) == 0.0
    # the paper's mode needs no walk and still turns on it
    assert heading_at_end(twist, standing_only, "paper") > 20.0


def test_the_estimator_says_what_a_calibration_without_the_walk_costs():
    from bridge.estimator import ESTIMATORS

    cal = Calibration.from_standing([8.75] * 8)
    assert "no walk calibration" in ESTIMATORS["improved"].missing(cal)
    assert ESTIMATORS["improved"].missing(None) is not None
    assert ESTIMATORS["paper"].missing(cal) is None
    src = SimSource("stand", paced=False)
    assert ESTIMATORS["improved"].missing(src.first_run_calibration()) is None


def test_run_says_once_what_is_missing_without_the_walk(tmp_path, isolated_config):
    src = SimSource("turn_left", paced=False, seed=6)
    cal = src.first_run_calibration()
    plain = Calibration(cal.standing_kg, cal.twist_right_kg, cal.twist_left_kg)
    path = tmp_path / "cal.json"
    path.write_text(json.dumps(plain.to_json_dict()))
    r = run("run", "--source", "sim://turn_left?seconds=4&paced=0&seed=6", *QUIET,
            "--calibration", str(path), "--seconds", "30")
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("no walk calibration") == 1, r.stderr
    assert re.search(r"heading\s+\+0\.0 deg", r.stdout), r.stdout
    # with the walk: no such line, and the twist turns
    path.write_text(json.dumps(cal.to_json_dict()))
    r = run("run", "--source", "sim://turn_left?seconds=4&paced=0&seed=6", *QUIET,
            "--calibration", str(path), "--seconds", "30")
    assert r.returncode == 0 and "no walk calibration" not in r.stderr + r.stdout
    heading = float(re.search(r"heading\s+([-+\d.]+) deg", r.stdout).group(1))
    assert heading < -20.0, r.stdout


def test_the_status_names_the_missing_walk():
    from bridge.runtime.service import Service

    with SimSource("step", seconds=2, paced=False) as src:
        cal = Calibration.from_standing(src.true_calibration().standing_kg)
        svc = Service(src, [], calibration=cal)
        svc.run(seconds=1.0)
        assert "no walk calibration" in svc.status().missing
    with SimSource("step", seconds=2, paced=False) as src:
        svc = Service(src, [], calibration=src.first_run_calibration())
        svc.run(seconds=1.0)
        assert svc.status().missing == ""


def test_simulated_slippers_calibrate_first_and_replay_reproduces_the_run(tmp_path,
                                                                          isolated_config):
    """A run of the simulated slippers without a calibration file takes the first-run
    calibration (stand, walk, twists) and records it with the estimator's settings; the
    replay with no flags gives the live run's heading and travel."""
    cfg = isolated_config / "config.toml"
    # a config unlike the defaults: the other mode's gains, a tall user, a smaller turn
    cfg.write_text('version = 4\n[estimator]\nmode = "improved"\ntheta_max_deg = 60.0\n'
                   'foot_step_gain = [8.0, 1.0, 8.0]\n[body]\nheight_m = 1.92\n')
    rec = tmp_path / "tour.csv"
    r = run("run", "--source", "sim://tour?paced=0&seed=8", *QUIET, "--record", str(rec))
    assert r.returncode == 0, r.stderr
    # (on a terminal it says "the simulated user calibrated first: ..."; here, the sidecar)
    live_heading = float(re.search(r"heading\s+([-+\d.]+) deg", r.stdout).group(1))
    live_travel = float(re.search(r"travel\s+([\d.]+) m", r.stdout).group(1))
    meta = json.loads((tmp_path / "tour.csv.meta.json").read_text())
    assert meta["version"] == 2 and meta["calibration"]["gait"]
    assert meta["estimator"]["mode"] == "improved" and meta["estimator"]["height_m"] == 1.92
    assert meta["estimator"]["params"]["theta_max_deg"] == 60.0
    # the user's config goes back to the defaults: the replay must not read it
    cfg.unlink()
    r = run("replay", str(rec), "--out", str(tmp_path / "est.csv"))
    assert r.returncode == 0, r.stderr
    m = re.search(r"travel ([\d.]+) m, heading ([-+\d.]+) deg", r.stdout)
    assert (float(m.group(2)), float(m.group(1))) == pytest.approx(
        (live_heading, live_travel), abs=0.051), (r.stdout, live_heading, live_travel)
    assert r.stderr == ""        # nothing replaced, nothing to say
    # --mode replaces the recording's, and says so
    r = run("replay", str(rec), "--out", str(tmp_path / "paper.csv"), "--mode", "paper")
    assert r.returncode == 0 and "--mode paper replaces the improved mode of tour.csv.meta.json" \
        in r.stderr, r.stderr
    m2 = re.search(r"heading ([-+\d.]+) deg", r.stdout)
    assert float(m2.group(1)) != float(m.group(2))


def _recorded(tmp_path, name, seconds=3):
    """A walk recorded by ``record``: its CSV, its sidecar's path and what that says."""
    rec = tmp_path / f"{name}.csv"
    r = run("record", "--source", f"sim://walk_forward?seconds={seconds}&paced=0", *QUIET[:2],
            str(rec))
    assert r.returncode == 0, r.stderr
    meta = tmp_path / f"{name}.csv.meta.json"
    return rec, meta, json.loads(meta.read_text())


def test_replay_config_replaces_the_recorded_settings_and_says_so(tmp_path):
    rec, _meta, _data = _recorded(tmp_path, "w")
    cfg = tmp_path / "other.toml"
    cfg.write_text('version = 4\n[estimator]\nmode = "paper"\n[body]\nheight_m = 1.55\n')
    r = run("replay", str(rec), "--out", str(tmp_path / "o.csv"), "--config", str(cfg))
    assert r.returncode == 0, r.stderr
    assert "its estimator (paper) and height (1.55 m) replace the recording's (improved, 1.70 m)" \
        in r.stderr


def test_a_hand_edited_sidecar_gets_one_line(tmp_path):
    rec, meta, data = _recorded(tmp_path, "w")
    data["estimator"]["mode"] = "fancy"
    meta.write_text(json.dumps(data))
    r = run("replay", str(rec), "--out", str(tmp_path / "o.csv"))
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert "w.csv.meta.json: estimator:" in r.stderr and "fancy" in r.stderr


def test_a_twin_calibration_is_the_one_a_visible_calibrate_writes(tmp_path, isolated_config):
    """The simulated first run is the same flow as ``calibrate`` on the same simulated user."""
    out = tmp_path / "cal.json"
    r = run("calibrate", "--source", "sim://stand?paced=0&seed=9", "--countdown", "0.5",
            "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "walking..." in r.stdout and "of 6 steps per foot" in r.stdout
    written = json.loads(out.read_text())
    twin = SimSource("stand", paced=False, seed=9).first_run_calibration()
    assert written["gait"]["steps"] == list(twin.gait.steps)
    assert written["standing_kg"] == pytest.approx(list(twin.standing_kg), abs=1e-9)


@pytest.mark.parametrize("cell", [3, 7])
def test_a_flagged_dead_cell_mid_walk_does_not_turn_the_avatar(cell):
    """Issue 30: a cell the device flags dead is filled from its foot's others, which keeps the
    foot's diagonal, not its pairs: the improved mode then read every step's roll-over as a
    twist (user 10: 29.5 deg). While a cell is a fill it neither turns nor learns."""
    from bridge.core.frames import PHASE_AIR
    from bridge.offline.evaluation.heldout import STAND_S, first_run_calibration, max_turn_deg
    from bridge.offline.loadgen import Act, LoadGenerator, draw_user

    user = draw_user(10)
    cal = first_run_calibration(user)
    walk = LoadGenerator(user).run([Act(STAND_S), Act(16.0, True, (0.0, 0.35)), Act(2.0)])
    t_fault = STAND_S + 3.0
    rows = [(t, loads, None, 0) if t < t_fault else
            (t, [0.0 if k == cell else v for k, v in enumerate(loads)], None, 1 << cell)
            for t, loads in walk]
    frames = list(estimate_rows(rows, cal))
    assert max_turn_deg(frames, t_fault) <= 10.0
    # it still walks: the lean forward carries the avatar on
    assert frames[-1].travel.position[2] - frames[int(t_fault * 100)].travel.position[2] > 1.0
    assert any(f.phase == PHASE_AIR or not f.contact_r for f in frames if f.t_s > t_fault)


def test_the_calibrated_demo_tour_turns_both_ways():
    """The demo's tour, as `demo` plays it: the simulated user calibrates first (walk
    included), then walks forward, back, left and right, stands, and twists left then right.
    Before the twist was read against the walk calibration's neutral, the left twist turned -8
    deg (the sideways walks had leaked +0.055 into both feet's learned neutral)."""
    for seed in (1, 3):
        src, rows = sim_rows("tour", seed=seed)
        frames = list(estimate_rows(rows, src.first_run_calibration()))
        t_left = sum(d for name, d in TOUR[:TOUR.index(("turn_left", 4.0))])  # 21 s
        left = min(f.heading_deg for f in frames if f.t_s >= t_left)
        right = frames[-1].heading_deg - left
        assert left < -45.0, f"seed {seed}: the left twist turned {left:+.1f} deg"
        assert right > 45.0, f"seed {seed}: the right twist turned {right:+.1f} deg"
        # and nothing turned before the twists
        assert max(abs(f.heading_deg) for f in frames if f.t_s < t_left) < 3.0


def test_a_one_sided_improved_level_is_one_line_when_the_run_starts(tmp_path, isolated_config):
    """A level set on one side only is checked against the other side's (the walk's or the
    prior's) when the run starts: one line, not a traceback from the tick."""
    (isolated_config / "config.toml").write_text("version = 4\n[improved]\ntwist_off = 0.5\n")
    for source in ("sim://walk_forward?seconds=2&paced=0",
                   "sim://walk_forward?seconds=2&paced=0&first_run=0"):
        r = run("run", "--source", source, *QUIET)
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert "[improved]: improved: need 0 <= twist_off < twist_on" in r.stderr


def test_a_version_1_recording_says_which_estimator_replays_it(tmp_path):
    rec, meta, data = _recorded(tmp_path, "old", seconds=2)
    data["version"] = 1
    del data["estimator"], data["estimator_changes"]
    meta.write_text(json.dumps(data))
    r = run("replay", str(rec), "--out", str(tmp_path / "o.csv"))
    assert r.returncode == 0 and "when the default was paper" in r.stderr, r.stderr
    # an unreadable sidecar with --mode given: a warning, and the replay goes on
    meta.write_text("{not json")
    r = run("replay", str(rec), "--out", str(tmp_path / "p.csv"), "--mode", "paper")
    assert r.returncode == 0 and "replaying with what you gave" in r.stderr, r.stderr
    r = run("replay", str(rec), "--out", str(tmp_path / "q.csv"))
    assert r.returncode == 2 and "or pass --config FILE or --mode" in r.stderr


def test_a_locomotion_change_alone_is_no_estimator_retune(tmp_path):
    from bridge.runtime.service import Service
    from bridge.sinks.locomotion import LocomotionParams
    from bridge.sinks.recorder import RecorderSink

    with SimSource("step", seconds=2, paced=False) as src:
        rec = RecorderSink(tmp_path / "r.csv")
        svc = Service(src, [rec], calibration=src.first_run_calibration())
        svc.retune("improved", {}, LocomotionParams(walk_speed_mps=1.5), estimator=False)
        svc.retune("paper", {})
        svc.run()
        rec.close()
    changes = json.loads((tmp_path / "r.csv.meta.json").read_text())["estimator_changes"]
    assert [c["mode"] for c in changes] == ["paper"]
