"""The paper's rig control, implemented faithfully (Makara and Wakita), as ``mode = "paper"``.

Every equation number below refers to the paper; docs/algorithm.md maps each one to this code and
records every decision taken where the paper is silent or contradicts itself.

Order of updates in one frame (``step``):
 1. COGs from the loads: AllCOG, RCOG, LCOG (eqs 1-6).
 2. Contact per foot (hysteresis + dwell) -> support phase.
 3. Landing / support change bookkeeping: a foot that just landed keeps where it is (its base
    position RFBP/LFBP and base yaw become its current pose); when the support foot changes, both
    yaw bases are set to the new support foot's yaw (Final_rot is "added to the base").
 4. Turning: Final_rot (eqs 12-16), foot yaws, waist yaw.
 5. Swing-foot position (eqs 8-11); grounded feet stay put.
 6. Waist (eq 7): feet midpoint + rotated, gained moving average of the phase's COG.
 7. Head and hand rigs (3.2, 3.3) composed with the travel transform.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

from bridge.core.calibration import Calibration
from bridge.core.frames import (
    PHASE_AIR,
    PHASE_DOUBLE,
    PHASE_LEFT,
    PHASE_RIGHT,
    RigFrame,
    TrackedPoses,
)
from bridge.core.geometry import Pose, Vec3, rotate_xz
from bridge.core.layout import MODEL_LEFT, MODEL_RIGHT
from bridge.estimator.cog import all_cog, foot_cog, twist
from bridge.estimator.contact import ContactDetector
from bridge.estimator.filters import MovingAverage3
from bridge.estimator.in_place import InPlaceFeet
from bridge.estimator.params import HEAD_ROOT_RATIO, WAIST_HEIGHT_RATIO, EstimatorParams
from bridge.estimator.rig import compose_rig

# Below this total load (kg) the user is not on the slippers: no weight shares, no turning.
MIN_TOTAL_KG = 1.0
# Untracked hands hang at the sides of the waist (metres out and forward of it).
REST_HAND_OUT_M = 0.22
REST_HAND_FORWARD_M = 0.05


def final_rotation(d_r: float, d_l: float, w_r: float, w_l: float, d_r_max: float,
                   d_l_max: float, theta_max_deg: float) -> float:
    """Eq. (16): Final_rot = theta_max * (dR/dRmax * w_R + dL/dLmax * w_L), in degrees.

    Each ratio is clamped to [-1, 1]: theta_max is the largest turn one twist can give.
    """
    a = max(-1.0, min(1.0, d_r / d_r_max))
    b = max(-1.0, min(1.0, d_l / d_l_max))
    return theta_max_deg * (a * w_r + b * w_l)


class PaperEstimator:
    """Deterministic per-frame estimator: ``step(loads_kg, t_s, poses) -> RigFrame``.

    No I/O, threads or globals: identical live, in replay and in tests.
    """

    mode: ClassVar[str] = "paper"
    # the class of the mode's own parameters (the config's [improved] for that mode); None: the
    # paper's EstimatorParams are all there is
    params_type: ClassVar[type | None] = None
    # the EstimatorParams (the config's [estimator] keys) this mode does not read
    unused_params: ClassVar[tuple[str, ...]] = ()

    def __init__(self, calibration: Calibration, params: EstimatorParams | None = None,
                 mode_params: object | None = None) -> None:
        if mode_params is not None and type(self) is PaperEstimator:
            raise ValueError("the paper mode has no parameters of its own")
        self.calibration = calibration
        # the device's cells in the foot model the equations read (core/layout.py): the
        # slippers' loads as they are, a board's spread over each foot's corners
        layout = calibration.sensor_layout
        self._n_cells = layout.n
        # a board read as this user stands on it (Calibration.plate)
        plate = calibration.plate
        self._to_feet = layout.to_feet if plate is None else plate.to_feet
        nl = self._to_feet(calibration.standing_kg)
        self.params = params or EstimatorParams.defaults_for(nl)
        p = self.params
        self._nl = tuple(nl)
        self._nl_r = self._nl[MODEL_RIGHT]
        self._nl_l = self._nl[MODEL_LEFT]
        stand_r, stand_l = calibration.foot_standing_kg
        self._contact_r = ContactDetector(stand_r, p.contact)
        self._contact_l = ContactDetector(stand_l, p.contact)
        self._ma = MovingAverage3(p.ma_window_frames)
        # The waist rig at rest: over the feet midpoint, at waist height, facing +z.
        self._waist_rest_inv = Pose((0.0, p.waist_height_m, 0.0)).inverse()
        head_h = p.waist_height_m * HEAD_ROOT_RATIO / WAIST_HEIGHT_RATIO
        self._rest_head = Pose((0.0, head_h, 0.0))
        self._rest_left_hand = Pose((-REST_HAND_OUT_M, p.waist_height_m, REST_HAND_FORWARD_M))
        self._rest_right_hand = Pose((REST_HAND_OUT_M, p.waist_height_m, REST_HAND_FORWARD_M))
        half = p.stance_width_m / 2.0
        # Feet: current ground-plane position (x, z), height, yaw; base = where it last stood.
        self._r_pos = [half, 0.0]
        self._l_pos = [-half, 0.0]
        self._r_base = [half, 0.0]
        self._l_base = [-half, 0.0]
        self._r_y = self._l_y = 0.0
        self._r_yaw = self._l_yaw = 0.0
        self._r_yaw_base = self._l_yaw_base = 0.0
        self._was_down_r = self._was_down_l = True
        self._support: str | None = None  # last single-support foot: "r" or "l"
        self._in_place = InPlaceFeet(half)
        self.frames = 0

    # ----------------------------------------------------------------------------------------
    def step(self, loads_kg: Sequence[float], t_s: float,
             poses: TrackedPoses | None = None) -> RigFrame:
        # Loads and poses are checked where they come in, once: a frame's loads by its source
        # (sources/base.py drops and counts a non-finite one), a recording's rows by the reader
        # (protocols/csv_formats.py), the headset's and controllers' poses by the room
        # (runtime/room.py) or the reader. So ``loads_kg`` are finite kg here, one per cell
        # of the calibration's layout, as a tuple of floats (Calibration.counts_to_kg), a
        # list, or whatever rows a study builds.
        if len(loads_kg) != self._n_cells:
            raise ValueError(f"expected {self._n_cells} loads, got {len(loads_kg)}")
        loads = self._to_feet(loads_kg)
        self.frames += 1
        p = self.params
        cells_r, cells_l = loads[MODEL_RIGHT], loads[MODEL_LEFT]

        # 1. Centres of gravity, eqs 1-6.
        cog = all_cog(loads, self._nl, p.all_gain)
        rcog = foot_cog(cells_r, self._nl_r, p.foot_gain)
        lcog = foot_cog(cells_l, self._nl_l, p.foot_gain)

        # 2. Contact and phase.
        total_r, total_l = sum(cells_r), sum(cells_l)
        down_r = self._contact_r.update(total_r, t_s)
        down_l = self._contact_l.update(total_l, t_s)
        if down_r and down_l:
            phase = PHASE_DOUBLE
        elif down_r:
            phase = PHASE_RIGHT
        elif down_l:
            phase = PHASE_LEFT
        else:
            phase = PHASE_AIR

        # 3. Landing and support change.
        if down_r and not self._was_down_r:
            self._r_base = list(self._r_pos)
            self._r_yaw_base = self._r_yaw
        if down_l and not self._was_down_l:
            self._l_base = list(self._l_pos)
            self._l_yaw_base = self._l_yaw
        self._was_down_r, self._was_down_l = down_r, down_l
        support = "r" if phase == PHASE_RIGHT else "l" if phase == PHASE_LEFT else None
        if support is not None and support != self._support:
            base = self._r_yaw if support == "r" else self._l_yaw
            self._r_yaw_base = self._l_yaw_base = base
            self._support = support

        # 4. Turning, eqs 12-16.
        final_rot = self._turn(cells_r, cells_l, total_r, total_l, phase, t_s)
        prev_r_yaw, prev_l_yaw = self._r_yaw, self._l_yaw
        if phase == PHASE_DOUBLE:
            # Eq. 14, literally: all three terms over 2. With equal bases this is base + F/2, the
            # same waist yaw single support gives (eq. 15), so the waist does not jump.
            waist_yaw = (prev_r_yaw + prev_l_yaw + final_rot) / 2.0
        else:
            waist_yaw = (prev_r_yaw + prev_l_yaw) / 2.0
        self._r_yaw = self._r_yaw_base + final_rot if not down_r else self._r_yaw_base
        self._l_yaw = self._l_yaw_base + final_rot if not down_l else self._l_yaw_base

        # 5. Feet, eqs 8-11: only an airborne foot moves, driven by the other foot's COG.
        if not down_r:
            dx, dz = rotate_xz(self._r_yaw, *self._swing_drive("r", lcog, t_s))
            self._r_pos = [self._r_base[0] + dx, self._r_base[1] + dz]
            # Eq. 9 uses the foot's own RCOG_y (the text's "grounded foot" would sink the foot).
            self._r_y = self._foot_height(
                "r", min(p.max_foot_lift_m, max(0.0, p.foot_step_gain[1] * rcog[1])), t_s)
        elif self._r_y != 0.0:
            self._r_y = self._foot_height("r", 0.0, t_s)    # down: on the ground
        if not down_l:
            dx, dz = rotate_xz(self._l_yaw, *self._swing_drive("l", rcog, t_s))
            self._l_pos = [self._l_base[0] + dx, self._l_base[1] + dz]
            self._l_y = self._foot_height(
                "l", min(p.max_foot_lift_m, max(0.0, p.foot_step_gain[1] * lcog[1])), t_s)
        elif self._l_y != 0.0:
            self._l_y = self._foot_height("l", 0.0, t_s)    # down: on the ground

        # 6. Waist, eq 7 (x, z) from the phase's COG.
        ma = self._waist_cog(phase, cog, rcog, lcog, t_s)
        wbp_x = (self._r_pos[0] + self._l_pos[0]) / 2.0
        wbp_z = (self._r_pos[1] + self._l_pos[1]) / 2.0
        ox, oz = rotate_xz(waist_yaw, p.waist_gain[0] * ma[0], p.waist_gain[2] * ma[2])
        waist_y = p.waist_height_m + p.waist_gain[1] * ma[1]
        waist = Pose.from_yaw(wbp_x + ox, waist_y, wbp_z + oz, waist_yaw)
        rfoot = Pose.from_yaw(self._r_pos[0], self._r_y, self._r_pos[1], self._r_yaw)
        lfoot = Pose.from_yaw(self._l_pos[0], self._l_y, self._l_pos[1], self._l_yaw)

        # 7. Travel and the head/hand rigs (3.2, 3.3): the waist rig's transform (from its rest
        # pose to now) applied to the measured poses.
        heading = self._heading()
        travel = Pose.from_yaw(wbp_x, 0.0, wbp_z, heading)
        shown = self._in_place.update(t_s, heading, wbp_x, wbp_z, waist, rfoot, lfoot, down_r,
                                      down_l, (waist_yaw, self._r_yaw, self._l_yaw))
        # A part that is not tracked (no headset, a stale stream) falls back to its rest pose
        # carried by the waist: the head over the waist, the hands hanging at its sides.
        rig_tf = waist.compose(self._waist_rest_inv)
        measured = poses if poses is not None else _UNTRACKED
        m_head, m_lh, m_rh = measured.head, measured.left_hand, measured.right_hand
        head = (compose_rig(rig_tf, m_head) if m_head is not None
                else rig_tf.compose(self._rest_head))
        lh = (compose_rig(rig_tf, m_lh) if m_lh is not None
              else rig_tf.compose(self._rest_left_hand))
        rh = (compose_rig(rig_tf, m_rh) if m_rh is not None
              else rig_tf.compose(self._rest_right_hand))
        return RigFrame(
            t_s=t_s, contact_r=down_r, contact_l=down_l, phase=phase,
            waist=waist, rfoot=rfoot, lfoot=lfoot,
            waist_yaw_deg=waist_yaw, rfoot_yaw_deg=self._r_yaw, lfoot_yaw_deg=self._l_yaw,
            heading_deg=heading, final_rot_deg=final_rot,
            cog_all=cog, cog_r=rcog, cog_l=lcog, travel=travel,
            head=head, left_hand=lh, right_hand=rh, measured=measured,
            body=shown.body, waist_in_place=shown.waist,
            rfoot_in_place=shown.rfoot, lfoot_in_place=shown.lfoot,
        )

    def set_untrusted_cells(self, mask: int) -> None:
        """The paper's mode reads what the fill keeps (the load, the centre of pressure and the
        standing diagonal of a foot): nothing changes."""

    def observe(self) -> dict[str, Any]:
        """What the last frame read besides its RigFrame (bridge.estimator.base): the paper's
        mode reads nothing more than eq. 16's Final_rot, which the RigFrame has."""
        return {}

    @classmethod
    def missing(cls, calibration: Calibration | None,
                mode_params: dict[str, Any] | None = None) -> str | None:
        """What this mode lacks in ``calibration`` (None: a standing baseline), with its own
        parameters ``mode_params``, and what that costs the user, as an untranslated sentence
        (``core.i18n.N_``); None if nothing."""
        return None

    # -- the paper's choices, as hooks a refined mode can replace ------------------------------
    def _turn(self, cells_r: Sequence[float], cells_l: Sequence[float], total_r: float,
              total_l: float, phase: str, t_s: float) -> float:
        """Final_rot (eqs 12-16) in degrees."""
        total = total_r + total_l
        if total <= MIN_TOTAL_KG:
            return 0.0
        d_r, d_l = twist(cells_r), twist(cells_l)
        w_r, w_l = total_r / total, total_l / total
        cal = self.calibration
        d_r_max = cal.twist_right_kg[0] if d_r >= 0 else -cal.twist_left_kg[0]
        d_l_max = cal.twist_right_kg[1] if d_l >= 0 else -cal.twist_left_kg[1]
        return final_rotation(d_r, d_l, w_r, w_l, d_r_max, d_l_max, self.params.theta_max_deg)

    def _swing_drive(self, foot: str, support_cog: Vec3, t_s: float) -> tuple[float, float]:
        """Eqs 8, 10: where the airborne ``foot`` goes from its base, in its own frame (x, z):
        FG times the other foot's COG."""
        g = self.params.foot_step_gain
        return g[0] * support_cog[0], g[2] * support_cog[2]

    def _foot_height(self, foot: str, target: float, t_s: float) -> float:
        """The ``foot``'s height this frame, given eq. 9's (0 on the ground): the paper's, at
        once."""
        return target

    def _waist_cog(self, phase: str, cog: Vec3, rcog: Vec3, lcog: Vec3, t_s: float) -> Vec3:
        """Eq. 7's MA(COG): the phase's COG averaged over the last frames. The height (not in
        the paper) always follows the whole-body AllCOG_y: the support foot's own COG_y reads
        double load in single support and would sink the waist at every step. Frames with
        neither foot down leave the average."""
        if phase == PHASE_DOUBLE:
            self._ma.push(cog)
        elif phase == PHASE_RIGHT:
            self._ma.push((rcog[0], cog[1], rcog[2]))
        elif phase == PHASE_LEFT:
            self._ma.push((lcog[0], cog[1], lcog[2]))
        return self._ma.value()

    def _heading(self) -> float:
        """The direction the feet stand in: the mean of the two yaw bases."""
        return (self._r_yaw_base + self._l_yaw_base) / 2.0


# no headset or controllers (one immutable instance for every frame without them)
_UNTRACKED = TrackedPoses()
