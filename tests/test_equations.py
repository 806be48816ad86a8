"""The paper's equations with hand-worked numbers (eqs 1-16), one behaviour per test."""

import pytest

from bridge.core.calibration import Calibration
from bridge.estimator.cog import all_cog, foot_cog, twist
from bridge.estimator.contact import ContactParams
from bridge.estimator.paper import PaperEstimator, final_rotation
from bridge.estimator.params import EstimatorParams

LOADS = [12.0, 8.0, 6.0, 4.0, 9.0, 7.0, 5.0, 3.0]
NL = [7.0] * 8
GAIN = (0.01, 0.02, 0.03)


def test_whole_body_cog_eqs_1_to_3():
    x, y, z = all_cog(LOADS, NL, GAIN)
    # (1) right mean 7.5 - left mean 6.0 = 1.5 kg -> 0.015 m to the right
    assert x == pytest.approx(0.015)
    # (2) mean(L - NL) = (54 - 56) / 8 = -0.25 kg -> lighter than standing = up 0.005 m
    assert y == pytest.approx(0.005)
    # (3) toes (12+4+9+3)/4 = 7.0, heels (8+6+7+5)/4 = 6.5 -> 0.5 kg forward -> 0.015 m
    assert z == pytest.approx(0.015)


def test_foot_cog_eqs_4_to_6():
    x, y, z = foot_cog(LOADS[0:4], NL[0:4], GAIN)
    assert x == pytest.approx(0.01 * ((12 + 8) / 2 - (6 + 4) / 2))   # (4) = 0.05
    assert y == pytest.approx(-0.02 * ((30 - 28) / 4))               # (5) = -0.01
    assert z == pytest.approx(0.03 * ((12 + 4) / 2 - (8 + 6) / 2))   # (6) = 0.03
    lx, ly, lz = foot_cog(LOADS[4:8], NL[4:8], GAIN)
    assert (lx, ly, lz) == pytest.approx((0.04, 0.02 * 1.0, 0.0))


def test_an_unloaded_foot_reads_as_lifted():
    _, y, _ = foot_cog([0.0] * 4, [7.0] * 4, GAIN)
    assert y == pytest.approx(0.02 * 7.0)


def test_twist_eqs_12_13_sign():
    # toe-right and heel-left loaded = a right (clockwise) twist = positive
    assert twist([12.0, 8.0, 6.0, 4.0]) == pytest.approx((12 + 6) / 2 - (8 + 4) / 2)
    assert twist([5.0, 9.0, 5.0, 9.0]) < 0


def test_final_rotation_eq_16():
    # 90 * (3/6 * 0.6 + (-1/4) * 0.4) = 90 * (0.3 - 0.1) = 18 deg
    assert final_rotation(3.0, -1.0, 0.6, 0.4, 6.0, 4.0, 90.0) == pytest.approx(18.0)
    # a twist beyond the calibrated maximum gives at most theta_max
    assert final_rotation(30.0, 30.0, 0.5, 0.5, 6.0, 4.0, 90.0) == pytest.approx(90.0)


# --- the turning state machine, eqs 14-15 and the support change ---------------------------

def _foot(total: float, delta: float = 0.0) -> list[float]:
    """Four cells of one foot carrying ``total`` kg with a right-twist pattern of +-delta."""
    q = total / 4.0
    return [q + delta, q - delta, q + delta, q - delta]


def _estimator() -> PaperEstimator:
    cal = Calibration.from_standing([7.0] * 8)   # each foot 28 kg; default twist max 5.6 kg
    params = EstimatorParams.defaults_for(cal.standing_kg,
                                          contact=ContactParams(dwell_s=0.0))
    return PaperEstimator(cal, params)


def test_double_support_twist_turns_the_waist_half_way_eq_14():
    est = _estimator()
    est.step(_foot(28) + _foot(28), 0.0)
    # dR = dL = 2.8 kg = half the maximum -> Final_rot = 90 * (0.5*0.5 + 0.5*0.5) = 45
    r = est.step(_foot(28, 1.4) + _foot(28, 1.4), 0.01)
    assert r.final_rot_deg == pytest.approx(45.0)
    assert r.waist_yaw_deg == pytest.approx((0 + 0 + 45) / 2)     # eq 14, all three over 2
    assert (r.rfoot_yaw_deg, r.lfoot_yaw_deg, r.heading_deg) == (0.0, 0.0, 0.0)
    # releasing the twist gives the waist back: double support alone never turns the avatar
    r = est.step(_foot(28) + _foot(28), 0.02)
    assert r.waist_yaw_deg == pytest.approx(0.0, abs=1e-9)


def test_a_twisted_step_turns_the_heading_by_final_rot():
    est = _estimator()
    t = 0.0

    def step(loads):
        nonlocal t
        t += 0.01
        return est.step(loads, t)

    step(_foot(28) + _foot(28))
    # left foot up, right foot carries 56 kg twisted right by dR = 2.8 -> ratio 0.5, w_R = 1
    r = step(_foot(56, 1.4) + [0.0] * 4)
    assert r.phase == "right"
    assert r.final_rot_deg == pytest.approx(45.0)
    assert r.lfoot_yaw_deg == pytest.approx(45.0)           # swing foot = base + Final_rot
    assert r.rfoot_yaw_deg == 0.0                           # support foot stays
    assert r.waist_yaw_deg == pytest.approx(0.0)            # eq 15 uses the previous yaws
    r = step(_foot(56, 1.4) + [0.0] * 4)
    assert r.waist_yaw_deg == pytest.approx(22.5)
    # the left foot lands where it turned to
    r = step(_foot(28) + _foot(28))
    assert r.lfoot_yaw_deg == pytest.approx(45.0)
    assert r.heading_deg == pytest.approx(22.5)
    # the right foot lifts: the support changes, both bases become the left foot's 45 deg
    r = step([0.0] * 4 + _foot(56))
    assert r.rfoot_yaw_deg == pytest.approx(45.0)
    assert r.heading_deg == pytest.approx(45.0)
    r = step(_foot(28) + _foot(28))
    assert (r.rfoot_yaw_deg, r.lfoot_yaw_deg) == pytest.approx((45.0, 45.0))
    assert r.heading_deg == pytest.approx(45.0)


def test_only_the_airborne_foot_moves_eqs_8_to_11():
    est = _estimator()
    est.step(_foot(28) + _foot(28), 0.0)
    # right foot up; the left foot leans forward: toes 2 kg heavier than heels per pair
    lean = [15.0, 13.0, 13.0, 15.0]           # tr, hr, hl, tl -> LCOG_z = G_z * 2 kg
    r = est.step([0.0] * 4 + lean, 0.01)
    gz = est.params.foot_gain[2]
    expected_dz = est.params.foot_step_gain[2] * gz * 2.0
    assert r.rfoot.position[2] == pytest.approx(expected_dz)
    assert r.rfoot.position[1] > 0.05           # lifted, eq 9 on the foot's own RCOG_y
    assert r.lfoot.position == (-0.1, 0.0, 0.0)  # the support foot stays put
    # after landing the right foot stays where it came down, whatever the loads do
    landed = est.step(_foot(28) + _foot(28), 0.02).rfoot.position
    assert landed[2] == pytest.approx(expected_dz) and landed[1] == 0.0
    r = est.step([20.0, 0.0, 0.0, 20.0] + _foot(28), 0.03)
    assert r.rfoot.position == landed


def test_waist_follows_the_moving_average_eq_7():
    est = _estimator()
    n = est.params.ma_window_frames
    forward = [10.0, 4.0, 4.0, 10.0] * 2      # both feet toe-loaded: AllCOG_z = G * 6 kg
    r = None
    for i in range(n):
        r = est.step(forward, i * 0.01)
    cog_z = est.params.all_gain[2] * 6.0
    assert r.waist.position[2] == pytest.approx(cog_z)          # window full of this COG
    r = est.step(_foot(28) + _foot(28), n * 0.01)
    # one neutral frame among n: the average moves by exactly 1/n of the step
    assert r.waist.position[2] == pytest.approx(cog_z * (n - 1) / n)
