"""What the board can tell (issue 34, part 3): on a Wii Balance Board the default estimator
walks and turns on the board's gestures, with the simulated user on a plate (core/plate.py)
that passes all, half or none of the warp (a soft, a middling and a rigid board: no document
gives a real board's, so every test holds at both ends). Each case runs the board's own
calibration first (stand, the walk, the twists), through the capture a user runs."""

import pytest

from bridge.core.plate import USER_STANCE, Plate
from bridge.offline.evaluation.suite import SUITE, run_case

CASES = {c.name: c for c in SUITE}


@pytest.fixture(scope="module", params=[0.0, 1.0], ids=["rigid", "soft"])
def plate(request):
    return Plate(USER_STANCE, request.param)


@pytest.mark.parametrize("name,sign", [("turn right", 1.0), ("turn left", -1.0)])
def test_the_boards_twist_turns_that_way(plate, name, sign):
    """Turning right presses the left toes and the right heel (the body's left side goes
    forward); turning left the mirror."""
    r = run_case(CASES[name], "improved", plate=plate)
    assert sign * r.turn_deg > 45.0
    assert r.step_error == 0


def test_stepping_in_place_stays_put_and_does_not_turn(plate):
    r = run_case(CASES["stepping in place 20 s"], "improved", plate=plate)
    assert r.creep_m < 0.5 and abs(r.false_turn_deg) < 3.0


@pytest.mark.parametrize("name,axis,sign", [("start-stop forward", 2, 1.0),
                                            ("start-stop left", 0, -1.0)])
def test_leaning_while_stepping_walks_that_way_and_stopping_stops(plate, name, axis, sign):
    """Forward is the feet's toe-heel balance; sideways the body's centre of pressure over a
    stride, which stepping alone does not move."""
    r = run_case(CASES[name], "improved", plate=plate)
    assert r.start_lag_s is not None and r.start_lag_s < 2.0
    assert r.stop_overrun_m < 0.05 and r.creep_m < 0.05
    assert abs(r.false_turn_deg) < 3.0


def test_a_straight_walk_does_not_turn(plate):
    r = run_case(CASES["straight walk 30 s"], "improved", plate=plate)
    assert abs(r.false_turn_deg) < 3.0


# -- real walks through a board ------------------------------------------------------------------
@pytest.mark.realdata
@pytest.mark.parametrize("warp", [0.0, 1.0], ids=["rigid", "soft"])
def test_real_walks_on_a_board_do_not_turn_and_step_as_recorded(gaitpdb_dir, warp):
    """The four real walks the tests read (the report fold: the board's levels were fitted on
    the tune fold, studies/board_levels.py), each foot put on a board: walk-calibrated on their
    first 20 s as a first run is, they turn less than 5 deg/min after it, and the board's
    lifted foot reads lifted: each foot's steps within 4 % of the record's own (the slippers
    hold 3 %; on a board the worst is GaCo01_01's left foot, 99 of 96, whose light
    touch-downs split: the stance the board is read with leaves room for a sideways lean,
    improved.py's ``_board_stance``)."""
    import dataclasses

    from bridge.core.layout import BOARD
    from bridge.estimator.improved import ImprovedEstimator
    from bridge.offline.evaluation.heldout import REAL_WALK_S, max_turn_deg
    from bridge.offline.gaitpdb import load_record
    from bridge.offline.replay import estimate_rows
    from tests.conftest import GAITPDB_RECORDS
    from tests.helpers import onsets

    board = Plate(USER_STANCE, warp)
    for name in GAITPDB_RECORDS:
        rec = load_record(gaitpdb_dir / f"{name}.txt")
        rows = [(t, board.from_feet(v)) for t, v, *_rest in rec.rows()]
        t0 = rows[0][0] + REAL_WALK_S
        made = []

        def learner(cal, params, made=made):
            made.append(ImprovedEstimator(cal, params, walk_calibration=True))
            return made[-1]

        for _rig in estimate_rows([r for r in rows if r[0] < t0], factory=learner,
                                  layout=BOARD):
            pass
        cal = dataclasses.replace(made[0].calibration, gait=made[0].gait_profile())
        every = list(estimate_rows(rows, cal, layout=BOARD))
        after = [f for f in every if f.t_s >= t0]
        minutes = (after[-1].t_s - after[0].t_s) / 60.0
        assert abs(max_turn_deg(after, after[0].t_s)) / minutes < 5.0, name
        for foot, total in (("r", rec.total_right_kg), ("l", rec.total_left_kg)):
            ours = onsets([getattr(f, f"contact_{foot}") for f in every])
            ref = onsets(list(total > 0.05 * rec.mass_kg))
            assert abs(ours - ref) <= max(2, 0.04 * ref), (name, foot, ours, ref)


# -- the board's calibration ---------------------------------------------------------------------
@pytest.mark.parametrize("warp,hidden", [(1.0, False), (0.0, True)], ids=["soft", "rigid"])
def test_a_board_calibrates_with_its_twists_or_says_it_hid_them(warp, hidden):
    """Stand, the walk and the twists, as for the slippers, with no tare. A soft board shows
    the twist with both feet down and it is captured; a rigid one hides it, and the
    calibration says so in one line and keeps the default size (turning while stepping reads
    whole stances, which any board shows). The walk learns where the feet stand."""
    from bridge.core.calibration import DEFAULT_TWIST_FRACTION
    from bridge.core.layout import BOARD
    from bridge.sources.sim import SimSource

    src = SimSource("stand", script=[("stand", None)], paced=False, layout=BOARD,
                    plate=Plate(USER_STANCE, warp))
    from bridge.calibration.capture import CalibrationCapture

    cap = CalibrationCapture(countdown_s=1.0, walk=True, layout=BOARD)
    assert "tare" not in cap.steps
    while not cap.done:
        src.follow_calibration_step(cap.step)
        f = src.read()
        assert f is not None and not cap.failed, cap.status.line()
        cap.feed(f.values, f.t_s)
    cal = cap.result
    assert cal is not None and cal.layout == "board"
    share = cal.twist_right_kg[0] / cal.foot_standing_kg[0]
    if hidden:
        assert len(cap.notes) == 2
        assert "right twist" in cap.notes[0] and "left twist" in cap.notes[1]
        assert share == pytest.approx(DEFAULT_TWIST_FRACTION, rel=0.02)
    else:
        assert cap.notes == [] and share > 0.1
        assert cal.twist_left_kg[1] < 0
    # where the feet stand, as the estimator reads it: the user's own, less the lean room
    assert cal.gait is not None and 0.35 < cal.gait.board_stance < USER_STANCE


def test_a_simulated_boards_stance_and_warp_are_url_options():
    from bridge.sources import open_source

    src = open_source("sim://board/step?stance=0.7&warp=0.2&paced=0&seconds=1")
    assert src.plate == Plate(0.7, 0.2)
    with pytest.raises(Exception, match="stance"):
        open_source("sim://board?stance=3")


def test_a_board_and_the_slippers_each_keep_their_own_calibration_file(tmp_path, monkeypatch):
    """``calibrate`` writes a board's calibration beside the slippers', never over it, and
    ``run --source board://`` reads the board's (it needs no tare, so only its layout says
    there is a file of the user's to read)."""
    import argparse
    import dataclasses

    from bridge.config.schema import Config, SourceConfig
    from bridge.core.calibration import Calibration, save_calibration
    from bridge.core.layout import BOARD
    from bridge.core.paths import default_calibration_path
    from bridge.ui.cli.flags import calibration_for

    monkeypatch.setenv("SLIPPER_BRIDGE_CONFIG_DIR", str(tmp_path))
    assert default_calibration_path().name == "calibration.json"
    assert default_calibration_path("board").name == "calibration-board.json"
    board = Calibration.from_standing((16.0, 19.5, 15.0, 19.5), layout=BOARD)
    save_calibration(board, default_calibration_path("board"))
    args = argparse.Namespace(calibration=None)
    got = calibration_for(args, dataclasses.replace(Config(), source=SourceConfig("board://")))
    assert got is not None and got.layout == "board"
    assert not default_calibration_path().exists()
    # simulated boards are not the user's own: no file is read for them
    sim = dataclasses.replace(Config(), source=SourceConfig("sim://board"))
    assert calibration_for(args, sim) is None
