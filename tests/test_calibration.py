"""The calibration file (validated, atomic) and the capture flow run against sim:// slippers."""

import json
import math
import os

import pytest

from bridge.calibration.capture import CalibrationCapture
from bridge.calibration.steps import PHASE_CAPTURING, PHASE_COUNTDOWN, PHASE_FAILED
from bridge.core.calibration import Calibration, load_calibration, save_calibration
from bridge.core.errors import CalibrationError
from bridge.sources.sim import SimSource, calibration_activity

GOOD = Calibration(standing_kg=(9.0, 8.0, 8.5, 9.5, 9.0, 8.0, 8.5, 9.5),
                   twist_right_kg=(7.0, 6.5), twist_left_kg=(-6.8, -7.1),
                   offset_counts=(1000.0,) * 8, scale_kg_per_count=(4.7e-5,) * 8,
                   user_mass_kg=70.0)


def test_round_trip(tmp_path):
    path = save_calibration(GOOD, tmp_path / "cal.json")
    assert load_calibration(path) == GOOD
    data = json.loads(path.read_text())
    assert data["format"] == "slipper-bridge-calibration" and data["version"] == 1


def _edit(tmp_path, **changes):
    d = GOOD.to_json_dict()
    d.update(changes)
    p = tmp_path / "cal.json"
    p.write_text(json.dumps(d))
    return p


@pytest.mark.parametrize(("changes", "field", "words"), [
    ({"standing_kg": [9.0] * 7}, "standing_kg", "has 7 values, expected 8"),
    ({"standing_kg": [9.0] * 7 + ["x"]}, "standing_kg[7]", "not a number"),
    ({"standing_kg": [9.0, 9.0, 0.1, 9.0, 9.0, 9.0, 9.0, 9.0]}, "standing_kg[2]", "dead"),
    ({"standing_kg": [9.0] * 7 + [70.0]}, "standing_kg[7]", "saturated"),
    ({"twist_right_kg": [7.0, -6.5]}, "twist_right_kg[1]", "wrong sign"),
    ({"twist_left_kg": [6.8, -7.1]}, "twist_left_kg[0]", "wrong sign"),
    ({"offset_counts": [8388607.0] * 8}, "offset_counts[0]", "saturated"),
    ({"standing_kg": [0.0] * 4 + [17.5] * 4}, "standing_kg[0]", "dead"),
    ({"twist_right_kg": [1e-9, 6.5]}, "twist_right_kg[0]", "every bit of noise"),
    ({"scale_kg_per_count": [4.7e-5] * 7 + [-50.0]}, "scale_kg_per_count[7]", "plausible"),
    ({"version": 99}, "version", "found 99"),
    ({"colour": "red"}, "colour", "unknown field"),
])
def test_validation_names_the_field(tmp_path, changes, field, words):
    p = _edit(tmp_path, **changes)
    with pytest.raises(CalibrationError) as e:
        load_calibration(p)
    msg = str(e.value)
    assert str(p) in msg and f"{field}:" in msg and words in msg
    assert "\n" not in msg


def test_nan_is_rejected(tmp_path):
    p = tmp_path / "cal.json"
    p.write_text(json.dumps(GOOD.to_json_dict()).replace("9.5", "NaN", 1))
    with pytest.raises(CalibrationError, match=r"standing_kg\[3\]: nan is not a finite number"):
        load_calibration(p)


def test_binary_garbage_is_a_clear_error(tmp_path):
    p = tmp_path / "cal.json"
    p.write_bytes(b"\xff\xfe\x00garbage\x80")
    with pytest.raises(CalibrationError, match="not a text file"):
        load_calibration(p)


def test_truncated_and_missing_files(tmp_path):
    p = save_calibration(GOOD, tmp_path / "cal.json")
    p.write_text(p.read_text()[:40])
    with pytest.raises(CalibrationError, match=r"not valid JSON.*truncated"):
        load_calibration(p)
    with pytest.raises(CalibrationError, match=r"no calibration file.*calibrate"):
        load_calibration(tmp_path / "none.json")


def test_a_failed_write_keeps_the_previous_file(tmp_path, monkeypatch):
    p = save_calibration(GOOD, tmp_path / "cal.json")
    before = p.read_bytes()

    def boom(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", boom)
    newer = Calibration.from_standing([10.0] * 8)
    with pytest.raises(OSError):
        save_calibration(newer, p)
    assert p.read_bytes() == before
    assert [f.name for f in tmp_path.iterdir()] == ["cal.json"]   # no temp file left behind


# --- capture flow against the simulated slippers ------------------------------------------

def run_capture(units: str, mass=None, misbehave=None, max_s=90.0, cell_mass=None):
    """Drive the capture with a simulated user who does what each prompt asks.

    ``misbehave`` maps a step to the activity the user wrongly does on the first try.
    """
    src = SimSource("stand", paced=False, units=units, seed=3, mass_kg=80.0)
    cap = CalibrationCapture(units=units, user_mass_kg=mass, countdown_s=1.0,
                             cell_mass_kg=cell_mass)
    wrong = dict(misbehave or {})
    phases, failures = [], []
    while not cap.done:
        step = cap.step
        act = wrong.get(step, step)
        src.set_activity(calibration_activity(act, cell_mass) if act.startswith("scale_")
                         else wrong.get(step, calibration_activity(step, cell_mass)))
        f = src.read()
        st = cap.feed(f.values, f.t_s)
        if not phases or phases[-1] != (st.step, st.phase):
            phases.append((st.step, st.phase))
        if cap.failed:
            failures.append(st.message)
            wrong.pop(step, None)
            cap.retry()
        assert f.t_s < max_s, "capture never finished"
    return cap, src, phases, failures


def test_capture_from_raw_counts_recovers_the_device(tmp_path):
    cap, src, phases, failures = run_capture("counts", mass=80.0)
    assert not failures
    assert [p for p in phases if p[1] == PHASE_CAPTURING] == [
        ("tare", PHASE_CAPTURING), ("stand", PHASE_CAPTURING), ("step_in_place", PHASE_CAPTURING),
        ("twist_right", PHASE_CAPTURING), ("twist_left", PHASE_CAPTURING)]
    assert phases[0] == ("tare", PHASE_COUNTDOWN)
    cal = cap.result
    # tare finds each cell's true offset to within a few codes (noise is 0.05 kg ~ 1000 codes)
    for got, true in zip(cal.offset_counts, src.device.offset_counts, strict=True):
        assert abs(got - true) < 300
    assert sum(cal.standing_kg) == pytest.approx(80.0, rel=1e-6)   # scaled to the given mass
    assert all(v > 0 for v in cal.twist_right_kg) and all(v < 0 for v in cal.twist_left_kg)
    # the stored file converts the device's codes to the loads the simulated user put on it
    path = save_calibration(cal, tmp_path / "c.json")
    again = load_calibration(path)
    f = SimSource("stand", seconds=1, paced=False, units="counts", seed=3, mass_kg=80.0).read()
    assert sum(again.counts_to_kg(f.values)) == pytest.approx(80.0, rel=0.1)


def test_reference_mass_gives_each_cell_its_own_scale():
    cap, src, phases, failures = run_capture("counts", mass=80.0, cell_mass=5.0)
    assert not failures
    assert [p[0] for p in phases if p[1] == PHASE_CAPTURING][1:9] == [
        f"scale_{k}" for k in range(8)]
    true = src.device.true_scale_kg_per_count()       # the simulated cells differ by up to 7 %
    assert max(true) / min(true) > 1.05
    for got, want in zip(cap.result.scale_kg_per_count, true, strict=True):
        assert got == pytest.approx(want, rel=0.01)


def test_per_cell_scale_keeps_a_raw_count_walk_straight():
    """Unequal cells read as a twist by the paper's eq. 12: only a per-cell scale keeps its walk
    from turning. The improved mode (the default) reads pairs, and keeps it straight either
    way."""
    from tests.helpers import run_sim

    kg_walk = run_sim("walk_forward", 6.0, seed=3, mass_kg=80.0, mode="paper")[-1]
    headings = {}
    for cell_mass in (None, 5.0):
        cal = run_capture("counts", mass=80.0, cell_mass=cell_mass)[0].result
        src = SimSource("walk_forward", seconds=6.0, paced=False, units="counts", seed=3,
                        mass_kg=80.0)
        from bridge.runtime.service import Service

        svc = Service(src, calibration=cal, mode="paper")
        svc.run()
        rig = svc.stats.last_rig
        src = SimSource("walk_forward", seconds=6.0, paced=False, units="counts", seed=3,
                        mass_kg=80.0)
        improved = Service(src, calibration=cal)
        improved.run()
        assert abs(improved.stats.last_rig.heading_deg) < 3.0
        headings[cell_mass] = rig.heading_deg
        if cell_mass:
            assert rig.travel.position[2] == pytest.approx(kg_walk.travel.position[2], rel=0.1)
    assert abs(headings[5.0] - kg_walk.heading_deg) < 6.0
    assert abs(headings[None]) > 3 * abs(headings[5.0])   # the nominal scale drifts visibly


def test_a_mass_that_spreads_evenly_cannot_set_the_scales(monkeypatch):
    import bridge.sources.sim_model as model

    monkeypatch.setattr(model, "POINT_SHARE", 0.25)   # a rigid sole: every cell takes 1/4
    src = SimSource("stand", paced=False, units="counts", seed=3)
    cap = CalibrationCapture(units="counts", countdown_s=0.5, cell_mass_kg=5.0)
    while not cap.failed:
        src.set_activity(calibration_activity(cap.step, 5.0))
        f = src.read()
        cap.feed(f.values, f.t_s)
        assert f.t_s < 60
    assert cap.step == "scale_7" and "could not be told apart" in cap.status.message


def test_capture_from_kg_skips_tare():
    cap, _, phases, failures = run_capture("kg")
    assert not failures and phases[0][0] == "stand"
    cal = cap.result
    assert cal.offset_counts is None
    assert sum(cal.standing_kg) == pytest.approx(80.0, rel=0.02)
    # the twists the simulated user made: CAL_TWIST * foot load / 2 = 0.4 * 40 / 2 = 8 kg
    assert cal.twist_right_kg == pytest.approx((8.0, 8.0), rel=0.1)
    assert cal.twist_left_kg == pytest.approx((-8.0, -8.0), rel=0.1)


@pytest.mark.parametrize(("step", "wrong", "words"), [
    ("stand", "empty", "stand on both"),
    ("scale_2", "empty", "barely moved"),
    ("scale_5", "stand", "the other slipper is loaded too"),
    ("scale_1", "scale_0", "swapped in the wiring"),
    ("twist_right", "stand", "barely registered the right twist"),
    ("twist_right", "twist_left", "wrong sign"),
    ("twist_left", "step", "a foot left the ground"),
])
def test_a_failed_step_says_why_and_can_be_retried(step, wrong, words):
    scale = step.startswith("scale_")
    cap, _, phases, failures = run_capture("counts" if scale else "kg", misbehave={step: wrong},
                                           cell_mass=5.0 if scale else None)
    assert len(failures) == 1 and words in failures[0]
    assert (step, PHASE_FAILED) in phases
    assert cap.result is not None and cap.done


def test_tare_with_someone_on_the_slippers_fails():
    cap, _, _, failures = run_capture("counts", misbehave={"tare": "step"})
    assert failures and "should be empty" in failures[0]
    assert cap.result is not None


def test_a_cell_without_readings_fails_the_step():
    cap = CalibrationCapture(units="kg", countdown_s=0.5)
    t = 0.0
    while cap.status.phase != PHASE_CAPTURING:
        cap.feed([10.0] * 8, t)
        t += 0.01
    st = cap.feed([10.0] * 8, t, faults=1 << 6)
    assert st.phase == PHASE_FAILED
    assert "L6 (left heel-left) gave no reading" in st.message
    cap.retry()
    assert cap.status.phase == PHASE_COUNTDOWN


def test_status_reports_countdown_and_progress():
    cap = CalibrationCapture(units="kg", countdown_s=3.0)
    st = cap.feed([10.0] * 8, 0.0)
    assert st.phase == PHASE_COUNTDOWN and st.seconds_left == pytest.approx(3.0)
    assert "Starting in 3 s" in st.line()
    st = cap.feed([10.0] * 8, 3.1)
    assert st.phase == PHASE_CAPTURING and 0.0 <= st.progress < 1 / 3
    assert math.isclose(st.seconds_left, 3.0, abs_tol=0.11)
