"""The sensor layout as data (issue 34, part 1): the slippers' layout is the paper's numbering,
and a layout with fewer cells gives the estimator's foot model what it measured, no more."""

import math

import pytest

from bridge.core.layout import BOARD, HEEL, LEFT, RIGHT, SLIPPERS, TOES, Cell, SensorLayout
from bridge.estimator.cog import twist


def test_the_slippers_are_the_papers_numbering():
    assert SLIPPERS.names == ("L0", "L1", "L2", "L3", "L4", "L5", "L6", "L7")
    assert SLIPPERS.feet == ((0, 1, 2, 3), (4, 5, 6, 7))
    # mirroring the body: the right slipper's toe-right is the left slipper's toe-left
    assert SLIPPERS.mirror == (7, 6, 5, 4, 3, 2, 1, 0)
    assert SLIPPERS.corners
    loads = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)
    assert SLIPPERS.to_feet(loads) is loads          # the foot model itself: nothing copied
    assert SLIPPERS.describe(0b0110_0000) == "L5, L6 (left heel-right, left heel-left)"


def _foot(load, toes_minus_heel, side=0.0):
    """One foot in the foot model (toe-right, heel-right, heel-left, toe-left)."""
    f, m, s = load, toes_minus_heel, side
    return [(f + m + s) / 4, (f - m + s) / 4, (f - m - s) / 4, (f + m - s) / 4]


def test_a_board_keeps_the_load_and_its_centre_and_has_no_twist_within_a_foot():
    tl, tr, bl, br = 12.0, 20.0, 30.0, 9.0
    model = BOARD.to_feet((tl, tr, bl, br))
    right, left = model[0:4], model[4:8]
    # what any board measures for sure is kept: the total and the centre of pressure
    assert sum(model) == pytest.approx(tl + tr + bl + br)
    nl = (0.0,) * 8
    gain = (1.0, 1.0, 1.0)
    from bridge.core.plate import K_Z
    from bridge.estimator.cog import all_cog

    # fore-aft: toes minus heels of the whole body, in the foot model's units (core/plate.py)
    assert all_cog(model, nl, gain)[2] == pytest.approx((tl + tr - bl - br) / K_Z / 4)
    # what it cannot measure reads as nothing: no twist within a foot
    assert twist(right) == pytest.approx(0.0) and twist(left) == pytest.approx(0.0)
    assert not BOARD.corners
    # mirrored, the left toes read what the right toes did
    assert BOARD.mirrored((tl, tr, bl, br)) == [tr, tl, br, bl]
    assert BOARD.feet == ((1, 3), (0, 2))


@pytest.mark.parametrize("warp", [0.0, 0.5, 1.0])
def test_a_lifted_foot_reads_lifted_on_a_stiff_board_too(warp):
    """A rigid board puts a quarter of a one-footed user's weight on the far cells (the foot
    stands nearer the middle than the cells are): read as cells under feet, that foot never
    left the ground. Read through the plate, it did, and the standing foot's heel-to-toe
    balance is its own on any board."""
    from bridge.core.plate import USER_STANCE, Plate

    board = Plate(USER_STANCE, warp).from_feet(_foot(70.0, 12.0) + _foot(0.0, 0.0))
    tl, _tr, bl, _br = board
    if warp == 0.0:
        assert (tl + bl) / sum(board) > 0.2      # what the cells under the lifted foot carry
    model = BOARD.to_feet(board)
    right, left = model[0:4], model[4:8]
    assert sum(left) == pytest.approx(0.0, abs=1e-9)
    assert sum(right) == pytest.approx(70.0)
    assert (right[0] + right[3]) - (right[1] + right[2]) == pytest.approx(12.0)


def test_an_even_stance_reads_each_foots_toe_heel_balance_where_the_board_shows_it():
    """The board's turning gesture (left toes and right heel) with both feet down shows only
    as the plate's warp: read in full on a soft board, not at all on a rigid one."""
    from bridge.core.plate import USER_STANCE, Plate

    feet = _foot(35.0, -6.0) + _foot(35.0, 6.0)
    for warp, seen in ((1.0, 6.0), (0.0, 0.0)):
        model = BOARD.to_feet(Plate(USER_STANCE, warp).from_feet(feet))
        m_r = model[0] + model[3] - model[1] - model[2]
        m_l = model[4] + model[7] - model[5] - model[6]
        assert (m_l - m_r) / 2 == pytest.approx(seen)
        assert sum(model[0:4]) == pytest.approx(35.0) and sum(model[4:8]) == pytest.approx(35.0)


def test_a_layout_that_leaves_a_corner_or_a_mirror_image_out_is_refused():
    half = (Cell("A", "a", RIGHT, TOES, 0), Cell("B", "b", RIGHT, HEEL, 0))
    with pytest.raises(ValueError, match="mirror"):
        SensorLayout("half", "half a board", half)
    no_heels = (Cell("A", "a", RIGHT, TOES, 0), Cell("B", "b", LEFT, TOES, 0))
    with pytest.raises(ValueError, match="corner"):
        SensorLayout("toes", "toes only", no_heels)


def test_spreading_keeps_a_frame_finite_and_its_total():
    loads = (3.5, 0.0, 41.25, 7.0)
    model = BOARD.to_feet(loads)
    assert len(model) == 8 and all(math.isfinite(v) for v in model)
    assert sum(model) == pytest.approx(sum(loads))


# -- everything else asks the layout ------------------------------------------------------------
def _board_frames(seconds: float, stepping: bool = False):
    """A 70 kg user on a board: each foot's weight on its toes and heel, 55 % on the heels;
    stepping in place lifts one foot at a time from the 2nd second on."""
    from bridge.core.frames import LoadFrame

    n = int(seconds * 100)
    for i in range(n):
        t = i * 0.01
        right = left = 35.0
        if stepping and t >= 2.0:
            phase = (t - 2.0) % 1.0
            if phase < 0.35:
                right, left = 3.0, 67.0
            elif 0.5 <= phase < 0.85:
                right, left = 67.0, 3.0
        # TL, TR, BL, BR
        yield LoadFrame(t, (0.45 * left, 0.45 * right, 0.55 * left, 0.55 * right), seq=i)


class _BoardSource:
    """An IteratorSource of the board's layout (the real board source is issue 34, part 2)."""

    @staticmethod
    def open(frames):
        from bridge.sources.base import IteratorSource

        src = IteratorSource("test-board://", frames, paced=False)
        src.layout = BOARD
        return src


def test_a_source_of_another_layout_runs_through_the_whole_pipeline(tmp_path):
    # the service, the baseline, the load checks, the cell health, the estimator, the status
    # and a recording all take the source's four cells as they come
    from bridge.runtime.service import Service
    from bridge.sinks.recorder import RecorderSink

    src = _BoardSource.open(_board_frames(6.0, stepping=True))
    rec = RecorderSink(tmp_path / "board.csv", layout=BOARD)
    svc = Service(src, [rec])
    while svc.tick():
        pass
    rec.close()
    assert src.frames_read == 600 and src.bad_frames == 0 and svc.ready
    cal = svc.pipeline.calibration
    assert cal is not None and cal.layout == "board" and len(cal.standing_kg) == 4
    assert cal.foot_standing_kg == pytest.approx((35.0, 35.0), abs=0.5)
    rig = svc.stats.last_rig
    assert rig is not None and all(math.isfinite(v) for v in rig.waist.position)
    status = svc.status()
    assert status.layout is BOARD and len(status.loads_kg) == 4 and not status.cells
    header = (tmp_path / "board.csv").read_text().splitlines()[0]
    assert header.startswith("t,TL,TR,BL,BR,seq,status")
    # and a frame of the slippers' eight cells is no frame of this source's: counted, skipped
    from bridge.core.frames import LoadFrame

    wrong = _BoardSource.open(iter([LoadFrame(0.0, (8.75,) * 8)]))
    assert wrong.read(0.0) is None and wrong.bad_frames == 1


def test_stepping_on_the_board_reads_as_steps():
    # what the board measures of a step (the weight moving from one half to the other) is
    # what the estimator reads a step from: both feet leave the ground in turn
    from bridge.runtime.service import Service

    src = _BoardSource.open(_board_frames(8.0, stepping=True))
    svc = Service(src, [])
    lifted = {"r": 0, "l": 0}
    svc.observers.append(lambda status: (
        (rig := svc.stats.last_rig) is not None
        and (lifted.__setitem__("r", lifted["r"] + (not rig.contact_r)),
             lifted.__setitem__("l", lifted["l"] + (not rig.contact_l)))))
    while svc.tick():
        pass
    assert lifted["r"] > 100 and lifted["l"] > 100


def test_a_calibration_of_another_layout_is_refused_in_one_line():
    from bridge.core.calibration import Calibration
    from bridge.core.errors import CalibrationError
    from bridge.runtime.pipeline import Pipeline

    board = Calibration.from_standing((15.75, 15.75, 19.25, 19.25), layout=BOARD)
    with pytest.raises(CalibrationError, match=r"of board .* the source gives slippers"):
        Pipeline(board)
    # a board's calibration file says so, a slippers' one says nothing (as before issue 34)
    assert board.to_json_dict()["layout"] == "board"
    assert "layout" not in Calibration.from_standing((8.75,) * 8).to_json_dict()
    again = Calibration.from_json_dict(board.to_json_dict())
    assert again.layout == "board" and again.standing_kg == board.standing_kg
    with pytest.raises(CalibrationError, match="layout: unknown sensor layout 'insoles'"):
        Calibration.from_json_dict({**board.to_json_dict(), "layout": "insoles"})


def test_what_a_source_is_comes_from_its_backend_not_its_scheme():
    from bridge.sources import describe_source

    for port in ("COM3", "/dev/ttyUSB0", "serial:///dev/ttyACM0", "socket://10.0.0.2:7000"):
        info = describe_source(port)
        assert info.device and info.needs_tare and info.layout is SLIPPERS, port
    sim = describe_source("sim://tour")
    assert not sim.device and not sim.needs_tare
    assert describe_source("sim://stand?units=counts").needs_tare
    replay = describe_source("replay://walk.csv")
    assert not replay.device and not replay.needs_tare


def test_a_board_recording_replays_live_and_offline_with_its_own_columns(tmp_path):
    # issue 34, part 4: record writes a board's columns; replay:// and replay read them back
    from bridge.offline.replay import replay_file
    from bridge.runtime.service import Service
    from bridge.sinks.recorder import RecorderSink
    from bridge.sources import describe_source, open_source

    src = open_source("sim://board/walk_forward?paced=0&seconds=6")
    assert src.layout is BOARD and describe_source("sim://board").layout is BOARD
    rec = RecorderSink(tmp_path / "walk.csv", layout=src.layout)
    Service(src, [rec]).run()
    rec.close()
    assert (tmp_path / "walk.csv").read_text().startswith("t,TL,TR,BL,BR,")
    again = open_source(f"replay://{tmp_path / 'walk.csv'}?paced=0")
    assert again.layout is BOARD
    assert describe_source(f"replay://{tmp_path / 'walk.csv'}").layout is BOARD
    first = again.read(0.0)
    assert first is not None and len(first.values) == 4
    again.close()
    summary = replay_file(tmp_path / "walk.csv", tmp_path / "out.csv")
    # the simulated user walks forward on the board: steps with both feet, and travels
    assert summary.calibration.layout == "board"
    assert summary.steps_r >= 3 and summary.steps_l >= 3 and summary.travel_m > 1.0


def test_a_simulated_board_has_no_raw_codes():
    from bridge.core.errors import ConfigError
    from bridge.sources import open_source

    with pytest.raises(ConfigError, match="gives kg: it has no raw codes"):
        open_source("sim://board?units=counts")
