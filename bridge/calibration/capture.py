"""The calibration capture flow as a reusable state machine (command line, tray, dashboard).

Steps: tare (empty slippers; raw-count sources only), optionally a reference mass over each of
the 8 cells in turn (per-cell scale; raw-count sources with ``cell_mass_kg``), stand still,
the walk (stepping in place, straight: the user's own roll-over and twist noise, which the
default estimator needs before it turns the avatar; ``walk=False`` leaves it out), twist right,
twist left. The walk's strides are counted as they come (``CaptureStatus.strides``), and too
few clean ones fail the step with a line saying what to do.
Each step has a countdown, a capture window and a plausibility check; a failed check stops in
phase ``failed`` with a message until ``retry()`` repeats that step. Feed it every sample with
``feed(values, t_s)``; time is an argument, so the flow runs the same against ``sim://``.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from bridge.calibration.cell_scale import solve_scales
from bridge.calibration.steps import (
    BOARD_TWIST_HIDDEN,
    INSTRUCTIONS,
    PHASE_CAPTURING,
    PHASE_COUNTDOWN,
    PHASE_DONE,
    PHASE_FAILED,
    STEP_NAMES,
    STEP_STAND,
    STEP_TARE,
    STEP_TWIST_LEFT,
    STEP_TWIST_RIGHT,
    STEP_WALK,
    scale_cell,
    scale_step,
)
from bridge.calibration.twists import read_twist
from bridge.core.calibration import (
    HX711_MAX_CODE,
    HX711_MIN_CODE,
    MAX_BODY_KG,
    MIN_BODY_KG,
    NOMINAL_COUNTS_PER_KG,
    SATURATION_MARGIN_CODES,
    Calibration,
)
from bridge.core.errors import CalibrationError
from bridge.core.gait import GaitProfile
from bridge.core.i18n import _, ngettext
from bridge.core.layout import RIGHT, SLIPPERS, SensorLayout

if TYPE_CHECKING:
    from bridge.estimator.improved import ImprovedEstimator

COUNTDOWN_S = 3.0
CAPTURE_S = {STEP_TARE: 2.0, STEP_STAND: 3.0, STEP_TWIST_RIGHT: 3.0, STEP_TWIST_LEFT: 3.0,
             STEP_WALK: 12.0}
WALK_MIN_STEPS = 6            # per foot, while stepping in place
SETTLE_AFTER_WALK_S = 1.5     # the least countdown after the walk: stop and stand still
# Plausibility limits.
TARE_MAX_STD_KG = 0.5         # the empty slippers must be still
STAND_MAX_STD_KG = 3.0        # the total may wobble this much while standing still
STAND_FOOT_SHARE = (0.3, 0.7)
MASS_TOLERANCE = 0.25         # stand total vs. the mass the user gave
SCALE_MIN_SHARE = 0.3         # the reference mass must move its foot's cells by this much


@dataclass(frozen=True)
class CaptureStatus:
    step: str
    step_index: int
    step_count: int
    phase: str
    instruction: str
    seconds_left: float
    progress: float        # of the whole flow, 0..1
    message: str = ""
    strides: tuple[int, int] | None = None   # the walk: clean steps so far, and needed (per foot)

    def line(self) -> str:
        k = scale_cell(self.step)
        name = (_("scale_{k}").format(k=k) if k is not None
                else _(STEP_NAMES.get(self.step, self.step)))
        head = f"[{self.step_index + 1}/{self.step_count}] {name}"
        if self.phase == PHASE_COUNTDOWN:
            return _("{step}: {instruction} Starting in {seconds} s").format(
                step=head, instruction=self.instruction, seconds=math.ceil(self.seconds_left))
        if (self.phase == PHASE_CAPTURING and self.strides is not None
                and self.strides[0] >= self.strides[1]):
            return _("{step}: walking... {steps} steps per foot, enough; keep on for "
                     "{seconds:.1f} s").format(step=head, steps=self.strides[0],
                                                seconds=self.seconds_left)
        if self.phase == PHASE_CAPTURING and self.strides is not None:
            return _("{step}: walking... {steps} of {needed} steps per foot, {seconds:.1f} s "
                     "left").format(step=head, steps=self.strides[0], needed=self.strides[1],
                                    seconds=self.seconds_left)
        if self.phase == PHASE_CAPTURING:
            return _("{step}: hold... {seconds:.1f} s").format(step=head,
                                                                seconds=self.seconds_left)
        if self.phase == PHASE_FAILED:
            return _("{step} failed: {message}").format(step=head, message=self.message)
        return _("Calibration complete.")


class CalibrationCapture:
    """Drive with ``feed(values, t_s)``; read ``status``; on success ``result`` holds the file."""

    def __init__(self, units: str = "kg", user_mass_kg: float | None = None,
                 countdown_s: float = COUNTDOWN_S, capture_s: dict[str, float] | None = None,
                 counts_per_kg: float = NOMINAL_COUNTS_PER_KG,
                 cell_mass_kg: float | None = None, walk: bool = True,
                 layout: SensorLayout = SLIPPERS) -> None:
        if units not in ("kg", "counts"):
            raise ValueError("units must be 'kg' or 'counts'")
        if cell_mass_kg is not None and (units != "counts" or not cell_mass_kg > 0):
            raise ValueError("a per-cell scale needs a raw-count source and a positive mass")
        self.units = units
        self.cell_mass_kg = cell_mass_kg
        self.layout = layout
        n = layout.n
        scale_steps = [scale_step(k) for k in range(n)] if cell_mass_kg else []
        self.steps = ([STEP_TARE] if units == "counts" else []) + scale_steps + [
            STEP_STAND, *([STEP_WALK] if walk else []), STEP_TWIST_RIGHT, STEP_TWIST_LEFT]
        self.nominal_scale = 1.0 / counts_per_kg
        self._scale_rows: dict[int, list[float]] = {}
        self.user_mass_kg = user_mass_kg
        self.countdown_s = countdown_s
        self.capture_s = dict(CAPTURE_S, **(capture_s or {}))
        self.scale = [1.0 / counts_per_kg] * n if units == "counts" else [1.0] * n
        self.offset = [0.0] * n
        self.result: Calibration | None = None
        self._index = 0
        self._phase = PHASE_COUNTDOWN
        self._phase_t0: float | None = None
        self._t = 0.0
        self._samples: list[list[float]] = []
        self._message = ""
        self._standing: list[float] | None = None
        self._twist_right: tuple[float, float] | None = None
        # what the user should know of a calibration that succeeded (a line each)
        self.notes: list[str] = []
        self._times: list[float] = []
        self._walker: ImprovedEstimator | None = None   # the walk's learner, while it captures
        self._gait: GaitProfile | None = None           # what the walk taught

    # -- public --------------------------------------------------------------------------------
    @property
    def step(self) -> str:
        return self.steps[min(self._index, len(self.steps) - 1)]

    @property
    def done(self) -> bool:
        return self._phase == PHASE_DONE

    @property
    def failed(self) -> bool:
        return self._phase == PHASE_FAILED

    @property
    def status(self) -> CaptureStatus:
        n = len(self.steps)
        if self._phase == PHASE_DONE:
            return CaptureStatus("done", n - 1, n, PHASE_DONE, "", 0.0, 1.0)
        elapsed = 0.0 if self._phase_t0 is None else self._t - self._phase_t0
        if self._phase == PHASE_COUNTDOWN:
            left, frac = max(0.0, self._countdown_s() - elapsed), 0.0
        elif self._phase == PHASE_CAPTURING:
            dur = self._capture_s(self.step)
            left, frac = max(0.0, dur - elapsed), min(1.0, elapsed / dur)
        else:
            left, frac = 0.0, 0.0
        strides = None
        if self.step == STEP_WALK and self._phase == PHASE_CAPTURING:
            strides = (self._walk_steps(), WALK_MIN_STEPS)
        return CaptureStatus(self.step, self._index, n, self._phase, self.instruction(self.step),
                             left, (self._index + frac) / n, self._message, strides)

    def instruction(self, step: str) -> str:
        k = scale_cell(step)
        if k is None:
            return _(INSTRUCTIONS[step])
        return _("Step off. Put the {mass:g} kg reference mass right over the {cell} cell and "
                 "nothing else on the slippers.").format(mass=self.cell_mass_kg,
                                                         cell=self.layout.label(k))

    def retry(self) -> None:
        """Repeat the step that failed (from its countdown)."""
        if self._phase != PHASE_FAILED:
            return
        self._start_phase(PHASE_COUNTDOWN, None)

    def feed(self, values: Sequence[float], t_s: float, faults: int = 0) -> CaptureStatus:
        """One sample; ``faults`` has bit k set when cell k gave no reading in it (the device
        flags it). A fault while a step captures fails that step: a held value is no reading."""
        self._t = t_s
        if self._phase in (PHASE_DONE, PHASE_FAILED):
            return self.status
        if faults and self._phase == PHASE_CAPTURING:
            names = self.layout.names
            cells = [f"{names[k]} ({self.layout.label(k)})" for k in range(self.layout.n)
                     if faults & (1 << k)]
            self._fail(_("{cells} gave no reading during this step; check the wiring of that "
                         "cell and its amplifier").format(cells=", ".join(cells)))
            return self.status
        if self._phase_t0 is None:
            self._phase_t0 = t_s
        elapsed = t_s - self._phase_t0
        if self._phase == PHASE_COUNTDOWN:
            if elapsed >= self._countdown_s():
                self._start_phase(PHASE_CAPTURING, t_s)
                self._take(values, t_s)
        elif self._phase == PHASE_CAPTURING:
            self._take(values, t_s)
            if elapsed >= self._capture_s(self.step):
                self._finish_step()
        return self.status

    # -- internals -------------------------------------------------------------------------------
    def _take(self, values: Sequence[float], t_s: float) -> None:
        sample = [float(v) for v in values]
        self._samples.append(sample)
        self._times.append(t_s)
        if self.step == STEP_WALK:
            if self._walker is None:
                self._walker = self._new_walker()
            self._walker.step(self._kg(sample), t_s)

    def _new_walker(self) -> ImprovedEstimator:
        """The estimator's own learner over the walk (``walk_calibration``: nothing the feet
        share while stepping straight is a turn or a lean); the twist maxima do not enter what
        it learns, so the standing loads' defaults serve until the twists are captured."""
        from bridge.estimator.improved import ImprovedEstimator

        assert self._standing is not None
        return ImprovedEstimator(Calibration.from_standing(self._standing, layout=self.layout),
                                 walk_calibration=True)

    def _walk_steps(self) -> int:
        """Clean steps of the walk so far, of the foot that took fewer (a stance the learner
        took in: neither too short nor too long)."""
        return min(self._walker.own_steps()) if self._walker is not None else 0

    def _start_phase(self, phase: str, t_s: float | None) -> None:
        self._phase = phase
        self._phase_t0 = t_s
        self._samples = []
        self._times = []
        self._walker = None
        if phase != PHASE_FAILED:
            self._message = ""

    def _fail(self, message: str) -> None:
        self._phase = PHASE_FAILED
        self._message = message

    def _countdown_s(self) -> float:
        """The countdown before this step: after the walk, long enough to finish the step in
        flight and stand (half a stride at the slowest cadence, 0.5 strides/s, and the weight
        settling), whatever ``countdown_s`` says."""
        after_walk = self._index > 0 and self.steps[self._index - 1] == STEP_WALK
        return max(self.countdown_s, SETTLE_AFTER_WALK_S) if after_walk else self.countdown_s

    def _capture_s(self, step: str) -> float:
        return self.capture_s.get(step, CAPTURE_S[STEP_TARE])

    def _kg(self, sample: Sequence[float]) -> list[float]:
        return [(v - o) * s for v, o, s in zip(sample, self.offset, self.scale, strict=True)]

    def _finish_step(self) -> None:
        step = self.step
        try:
            if step == STEP_TARE:
                self._check_tare()
            elif scale_cell(step) is not None:
                self._check_scale(scale_cell(step))  # type: ignore[arg-type]
            elif step == STEP_STAND:
                self._check_stand()
            elif step == STEP_WALK:
                self._check_walk()
            else:
                self._check_twist(step)
        except CalibrationError as e:
            self._fail(str(e))
            return
        self._index += 1
        if self._index >= len(self.steps):
            self._phase = PHASE_DONE
        else:
            self._start_phase(PHASE_COUNTDOWN, self._t)

    def _check_tare(self) -> None:
        cols = list(zip(*self._samples, strict=True))
        for k, col in enumerate(cols):
            m = statistics.fmean(col)
            if (m >= HX711_MAX_CODE - SATURATION_MARGIN_CODES
                    or m <= HX711_MIN_CODE + SATURATION_MARGIN_CODES):
                raise CalibrationError(_("{cell} sits at the HX711 limit ({code:.0f}): the "
                                         "amplifier is saturated; check that cell's wiring")
                                       .format(cell=self.layout.label(k), code=m))
            std_kg = statistics.pstdev(col) * self.scale[k]
            if std_kg > TARE_MAX_STD_KG:
                raise CalibrationError(_("{cell} moved by {kg:.2f} kg while the slippers should "
                                         "be empty; leave them untouched and retry")
                                       .format(cell=self.layout.label(k), kg=std_kg))
        self.offset = [statistics.fmean(c) for c in cols]

    def _check_scale(self, k: int) -> None:
        """One reference-mass capture; after the 8th, solve each foot's 4 scales."""
        assert self.cell_mass_kg is not None
        counts = [statistics.fmean(c) - o for c, o in
                  zip(zip(*self._samples, strict=True), self.offset, strict=True)]
        layout = self.layout
        right = layout.foot_of(k) == RIGHT
        foot, others = layout.feet if right else layout.feet[::-1]
        moved = sum(abs(counts[j]) for j in foot) * self.nominal_scale
        if moved < SCALE_MIN_SHARE * self.cell_mass_kg:
            raise CalibrationError((_("the right slipper barely moved ({kg:.2f} kg); is the "
                                      "mass on it?") if right else
                                    _("the left slipper barely moved ({kg:.2f} kg); is the "
                                      "mass on it?")).format(kg=moved))
        if sum(abs(counts[j]) for j in others) * self.nominal_scale > 0.5 * moved:
            raise CalibrationError(_("the other slipper is loaded too; only the reference "
                                     "mass may be on the slippers"))
        loaded = max(foot, key=lambda j: abs(counts[j]))
        if loaded != k and abs(counts[loaded]) > 1.5 * abs(counts[k]):
            raise CalibrationError(_(
                "the mass over {cell} ({name}) loaded {other_name} ({other}) most: are {name} "
                "and {other_name} swapped in the wiring, or is the mass off the cell?").format(
                    cell=layout.label(k), name=layout.names[k], other=layout.label(loaded),
                    other_name=layout.names[loaded]))
        self._scale_rows[k] = [counts[j] for j in foot]
        if k != layout.n - 1:
            return
        self.scale = solve_scales(self._scale_rows, layout, self.scale, self.nominal_scale,
                                  self.cell_mass_kg)

    def _check_stand(self) -> None:
        kg = [self._kg(s) for s in self._samples]
        totals = [sum(s) for s in kg]
        total = statistics.fmean(totals)
        if not MIN_BODY_KG <= total <= MAX_BODY_KG:
            raise CalibrationError(_("the slippers read {kg:.1f} kg in all; stand on both of "
                                     "them (if you are, the tare or the scale is wrong)")
                                   .format(kg=total))
        if statistics.pstdev(totals) > STAND_MAX_STD_KG:
            raise CalibrationError(_("the load moved too much; stand still and retry"))
        if self.user_mass_kg is not None:
            factor = self.user_mass_kg / total
            if self.units == "counts" and not self.cell_mass_kg:
                self.scale = [s * factor for s in self.scale]
                kg = [self._kg(s) for s in self._samples]
            elif abs(factor - 1.0) > MASS_TOLERANCE:
                raise CalibrationError(_("the slippers read {kg:.1f} kg but you gave "
                                         "{mass:.1f} kg; check the scale").format(
                                             kg=total, mass=self.user_mass_kg))
        nl = [statistics.fmean(c) for c in zip(*kg, strict=True)]
        right = sum(nl[k] for k in self.layout.feet[RIGHT]) / sum(nl)
        lo, hi = STAND_FOOT_SHARE
        if not lo <= right <= hi:
            raise CalibrationError(_("{share:.0%} of your weight is on the right foot; stand "
                                     "with it even on both feet and retry").format(share=right))
        # Dead or saturated cells are caught by the file's own validation.
        Calibration.from_standing(nl, layout=self.layout)
        self._standing = nl

    def _check_twist(self, step: str) -> None:
        assert self._standing is not None
        nl = self._standing
        best, hidden = read_twist(self.layout, nl, [self._kg(s) for s in self._samples],
                                  step == STEP_TWIST_RIGHT)
        if hidden:
            self.notes.append(_(BOARD_TWIST_HIDDEN[step == STEP_TWIST_RIGHT]))
        if step == STEP_TWIST_RIGHT:
            self._twist_right = best
            return
        assert self._twist_right is not None
        counts = self.units == "counts"
        self.result = Calibration(
            standing_kg=tuple(nl),
            twist_right_kg=self._twist_right,
            twist_left_kg=best,
            offset_counts=tuple(self.offset) if counts else None,
            scale_kg_per_count=tuple(self.scale) if counts else None,
            user_mass_kg=self.user_mass_kg,
            gait=self._gait,
            note="captured by slipper-bridge calibrate",
            layout=self.layout.name,
        )

    def _check_walk(self) -> None:
        """The walk: the user's own roll-over and twist noise (the improved estimator's gait
        profile), learned by the estimator's own learner as the frames came."""
        profile = self._walker.gait_profile() if self._walker is not None else None
        steps = self._walk_steps()
        if profile is None or steps < WALK_MIN_STEPS:
            raise CalibrationError(ngettext(
                "only {steps} clean step per foot was seen (at least {needed} are needed); "
                "lift each foot clear of the slipper, at your usual pace, and retry",
                "only {steps} clean steps per foot were seen (at least {needed} are needed); "
                "lift each foot clear of the slipper, at your usual pace, and retry",
                steps).format(steps=steps, needed=WALK_MIN_STEPS))
        self._gait = profile
