"""Estimator properties: determinism, left/right mirror symmetry, bad samples, head/hand rigs."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bridge.core.calibration import Calibration
from bridge.core.frames import LoadFrame, TrackedPoses
from bridge.core.geometry import Pose
from bridge.core.layout import SLIPPERS
from bridge.estimator import create_estimator
from bridge.runtime.room import RoomAnchor
from bridge.runtime.service import Service
from bridge.sources.base import IteratorSource
from tests.helpers import sim_frames


def mirrored_calibration(c: Calibration) -> Calibration:
    """The calibration of a mirror-image user: cells mirrored, twist maxima swapped and negated."""
    return Calibration(
        standing_kg=tuple(SLIPPERS.mirrored(c.standing_kg)),
        twist_right_kg=(-c.twist_left_kg[1], -c.twist_left_kg[0]),
        twist_left_kg=(-c.twist_right_kg[1], -c.twist_right_kg[0]),
    )


def _walk_loads(seed: int, seconds: float = 4.0) -> list[tuple[float, list[float]]]:
    frames = sim_frames("walk_right", seconds, seed=seed, noise_kg=0.3)
    return [(f.t_s, list(f.values)) for f in frames]


# A foot is either down (about its share of the weight) or up (about nothing), with random
# leans and twists: enough to cross the contact thresholds and exercise every phase.
foot_state = st.tuples(st.booleans(), st.lists(st.floats(0.0, 6.0), min_size=4, max_size=4))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(foot_state, foot_state), min_size=5, max_size=60),
       st.lists(st.floats(5.0, 12.0), min_size=8, max_size=8),
       st.floats(2.0, 6.0), st.floats(2.0, 6.0))
def test_mirroring_the_loads_mirrors_x_and_yaw(seq, nl, tw_r, tw_l):
    cal = Calibration(standing_kg=tuple(nl), twist_right_kg=(tw_r, tw_l),
                      twist_left_kg=(-tw_l * 0.8, -tw_r * 1.2))
    # the paper's mode: the improved one's first step from standing is read foot by foot in a
    # fixed order, which a frame lifting both feet at once (a hop) breaks (issue 30's note)
    est = create_estimator(cal, "paper")
    mir = create_estimator(mirrored_calibration(cal), "paper")
    for i, ((down_r, cells_r), (down_l, cells_l)) in enumerate(seq):
        loads = [(nl[k] * 2 if down_r else 0.0) + cells_r[k] for k in range(4)] + [
            (nl[4 + k] * 2 if down_l else 0.0) + cells_l[k] for k in range(4)]
        t = i * 0.0125
        a = est.step(loads, t)
        b = mir.step(SLIPPERS.mirrored(loads), t)
        assert (b.contact_r, b.contact_l) == (a.contact_l, a.contact_r)
        ax, ay, az = a.waist.position
        bx, by, bz = b.waist.position
        assert (bx, by, bz) == pytest.approx((-ax, ay, az), abs=1e-9)
        assert b.waist_yaw_deg == pytest.approx(-a.waist_yaw_deg, abs=1e-9)
        assert b.heading_deg == pytest.approx(-a.heading_deg, abs=1e-9)
        assert b.final_rot_deg == pytest.approx(-a.final_rot_deg, abs=1e-9)
        # the mirrored right foot is the original left foot, mirrored
        rx, ry, rz = b.rfoot.position
        lx, ly, lz = a.lfoot.position
        assert (rx, ry, rz) == pytest.approx((-lx, ly, lz), abs=1e-9)
        assert b.rfoot_yaw_deg == pytest.approx(-a.lfoot_yaw_deg, abs=1e-9)


def test_same_input_gives_the_same_output():
    rows = _walk_loads(seed=5)
    cal = Calibration.from_standing([8.75] * 8)
    runs = []
    for _ in range(2):
        est = create_estimator(cal)
        runs.append([est.step(loads, t) for t, loads in rows])
    assert runs[0] == runs[1]


def test_a_corrupt_sample_never_reaches_the_estimator():
    # Loads are checked once, where they come in (issue 33): the source drops a frame with a
    # NaN cell and counts it; the estimator reads the frames around it as a stream that lost
    # one, so the avatar neither jumps nor freezes.
    rows = _walk_loads(seed=2, seconds=3.0)
    cal = Calibration.from_standing([8.75] * 8)

    def run(corrupt: bool) -> tuple[list, IteratorSource]:
        def frames():
            for i, (t, loads) in enumerate(rows):
                v = list(loads)
                if corrupt and i == 150:
                    v[3] = math.nan
                yield LoadFrame(t, tuple(v), seq=i)

        src = IteratorSource("test://", frames(), paced=False)
        rigs: list = []
        svc = Service(src, [], calibration=cal)
        svc.observers.append(lambda status: rigs.append(svc.stats.last_rig))
        svc.run()
        return rigs, src

    clean, _src = run(False)
    dirty, src = run(True)
    assert src.bad_frames == 1 and len(dirty) == len(clean) - 1
    assert all(math.isfinite(v) for r in dirty for v in r.waist.position)
    # one lost sample shifts the estimate by no more than a centimetre
    assert math.dist(clean[-1].waist.position, dirty[-1].waist.position) < 0.01


def test_head_and_hands_ride_on_the_waist_rig():
    rows = [(f.t_s, f.values) for f in sim_frames("walk_forward", 6.0)]
    est = create_estimator(Calibration.from_standing([8.75] * 8))
    head = Pose.from_yaw(0.0, 1.65, 0.05, 10.0)
    hand = Pose((0.3, 1.1, 0.3))
    r = None
    for t, loads in rows:
        r = est.step(loads, t, TrackedPoses(head=head, right_hand=hand))
    assert r.travel.position[2] > 1.0
    # the avatar's head is the measured head carried by the waist rig from its rest pose (3.2):
    # rest waist (0, h, 0) -> now waist (x, y, z, yaw)
    w, h = r.waist, est.params.waist_height_m
    expected = w.compose(Pose((0.0, -h, 0.0))).compose(head)
    assert r.head.position == pytest.approx(expected.position)
    assert r.head.position[1] == pytest.approx(1.65 + w.position[1] - h)
    assert r.head.yaw_deg == pytest.approx(10.0 + r.waist_yaw_deg)
    assert r.right_hand.position[1] == pytest.approx(1.1 + w.position[1] - h)
    # the untracked left hand falls back: it hangs at the waist's left side and follows it
    rest = w.compose(Pose((0.0, -h, 0.0))).compose(Pose((-0.22, h, 0.05)))
    assert r.left_hand.position == pytest.approx(rest.position)
    assert r.measured.head == head and r.measured.left_hand is None
    # a NaN pose is dropped where it comes in (the room, before the estimator), and counted:
    # the head falls back to its rest pose over the waist
    dropped = []
    room = RoomAnchor((0.0, -0.10, -0.08))
    poses = room.to_slippers(TrackedPoses(head=Pose((math.nan, 1.6, 0.0))),
                             lambda: dropped.append(1))
    r = est.step(rows[-1][1], rows[-1][0] + 0.01, poses)
    assert dropped == [1] and r.measured.head is None and r.head.is_finite()
    assert r.head.position[1] == pytest.approx(1.70 * 0.87, abs=0.05)


def test_wrong_number_of_loads_is_an_error():
    est = create_estimator(Calibration.from_standing([8.75] * 8))
    with pytest.raises(ValueError, match="8 loads"):
        est.step([1.0] * 7, 0.0)
