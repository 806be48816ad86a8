"""``sim://SCENARIO``: simulated slippers playing a scripted scenario through the body model.

Options (URL query): ``rate_hz`` (default 100), ``seconds`` (length of a single-activity
scenario; default endless, ``tour`` has its own script), ``seed``, ``noise_kg``, ``mass_kg``,
``units`` (``kg`` after tare, or ``counts`` for raw HX711 codes with a per-cell offset and scale),
``paced`` (1: real time, 0: as fast as read), ``speed`` (pacing factor, 2 = twice real time),
``loop`` (repeat the script) and ``first_run`` (1: a run without a calibration file starts
from the simulated user's own first-run calibration, stand, walk and twists; 0: from a standing
baseline, or waiting for a calibration with raw codes, as a user who skipped it).

``sim://board`` and ``sim://board/SCENARIO`` put the same simulated user on a Wii Balance Board
(core/layout.py's ``BOARD``), in kg (a board's factory calibration needs no tare, so
``units=counts`` is refused). The board is a plate (core/plate.py): its cells read the feet's
total and centre of pressure, and of the rest the share ``warp`` (0 a rigid board .. 1 a soft
one, default 0.5); the user's feet stand at ``stance`` of the cells' half span (default 0.55,
hip-wide). On a board the user turns with the board's gesture (sim_model.py). Its first run
is the board's calibration: stand, the walk and the twists.
"""

from __future__ import annotations

import itertools
import random
from collections.abc import Iterator
from typing import Any

from bridge.calibration.capture import CalibrationCapture
from bridge.calibration.steps import (
    STEP_STAND,
    STEP_TARE,
    STEP_TWIST_LEFT,
    STEP_TWIST_RIGHT,
    STEP_WALK,
    scale_cell,
)
from bridge.core.calibration import NOMINAL_COUNTS_PER_KG, Calibration
from bridge.core.errors import ConfigError
from bridge.core.frames import LoadFrame
from bridge.core.i18n import _
from bridge.core.layout import BOARD, SLIPPERS, SensorLayout
from bridge.core.plate import SIM_WARP, USER_STANCE, Plate
from bridge.sources.base import UNIT_COUNTS, UNIT_KG, IteratorSource, SourceInfo
from bridge.sources.sim_model import ACTIVITIES, Activity, Realism, SimModel
from bridge.sources.urls import SourceUrl

DEFAULT_RATE_HZ = 100.0
LEAD_IN_S = 2.5   # single-activity scenarios start standing, so a baseline can be taken
# the simulated first run: a short countdown before each step (the user need not read it), and
# an end to a flow that should never fail
FIRST_RUN_COUNTDOWN_S = 0.5
FIRST_RUN_LIMIT_S = 120.0

# The demo tour: every scenario in turn, with pauses to stand.
TOUR: tuple[tuple[str, float], ...] = (
    ("stand", 2.5), ("step", 3.0), ("walk_forward", 4.0), ("walk_backward", 4.0),
    ("walk_left", 3.0), ("walk_right", 3.0), ("stand", 1.5), ("turn_left", 4.0),
    ("turn_right", 4.0), ("stand", 2.0),
)
SCENARIOS = ("stand", "step", "walk_forward", "walk_backward", "walk_left", "walk_right",
             "turn_left", "turn_right", "tour")


def scenario_script(name: str, seconds: float | None) -> list[tuple[str, float | None]]:
    """The (activity, duration) list of a scenario; a duration of None lasts for ever."""
    if name == "tour":
        return list(TOUR)
    if name not in SCENARIOS:
        raise ConfigError(f"sim://{name}: " + _("unknown scenario; choose one of {choices}")
                          .format(choices=", ".join(SCENARIOS)))
    if name == "stand":
        return [("stand", seconds)]
    return [("stand", LEAD_IN_S), (name, seconds)]


def script_duration(script: list[tuple[str, float | None]]) -> float | None:
    if any(d is None for _name, d in script):
        return None
    return sum(d for _name, d in script if d is not None)


# What the simulated user does when asked for each calibration step.
CALIBRATION_ACTIVITY = {STEP_TARE: "empty", STEP_STAND: "stand", STEP_TWIST_RIGHT: "twist_right",
                        STEP_TWIST_LEFT: "twist_left", STEP_WALK: "step"}


def calibration_activity(step: str, cell_mass_kg: float | None = None) -> str | Activity:
    """What the simulated user does for calibration ``step``: an activity's name, or, for a
    cell's scale step, the reference mass put over that cell."""
    k = scale_cell(step)
    if k is None:
        return CALIBRATION_ACTIVITY[step]
    return Activity(on_slippers=False, point_cell=k, point_mass_kg=cell_mass_kg or 0.0)


class SimDevice:
    """Raw-code personality of the simulated slippers: per-cell offset and scale (seeded)."""

    def __init__(self, seed: int) -> None:
        rng = random.Random(seed * 7919 + 17)
        n = SLIPPERS.n
        self.offset_counts = tuple(float(rng.randint(-400_000, 400_000)) for _k in range(n))
        self.counts_per_kg = tuple(NOMINAL_COUNTS_PER_KG * rng.uniform(0.93, 1.07)
                                   for _k in range(n))

    def encode(self, kg: list[float]) -> tuple[float, ...]:
        return tuple(float(round(o + v * s)) for v, o, s in
                     zip(kg, self.offset_counts, self.counts_per_kg, strict=True))

    def true_scale_kg_per_count(self) -> tuple[float, ...]:
        return tuple(1.0 / s for s in self.counts_per_kg)


class SimSource(IteratorSource):
    """Simulated slippers. ``activity`` can be overridden live (the calibration wizard uses it)."""

    rate_hz: float

    def __init__(self, scenario: str = "tour", rate_hz: float = DEFAULT_RATE_HZ,
                 seconds: float | None = None, seed: int = 1, noise_kg: float = 0.05,
                 mass_kg: float = 70.0, units: str = UNIT_KG, paced: bool = True,
                 loop: bool = False, url: str | None = None, realism: Realism | None = None,
                 script: list[tuple[str, float | None]] | None = None,
                 first_run: bool = True, layout: SensorLayout = SLIPPERS,
                 plate: Plate | None = None, **kw: object) -> None:
        """``plate``: a board's (its user's stance and its warp; the default board's when
        the layout has a plate)."""
        self.scenario = scenario
        self.layout = layout
        self.plate = (plate or Plate(USER_STANCE, SIM_WARP)) if layout.plate else None
        if layout is not SLIPPERS and units == UNIT_COUNTS:
            raise ConfigError(_("a simulated {device} gives kg: it has no raw codes "
                                "(units=counts)").format(device=_(layout.title)))
        # an explicit script (activity, seconds) replaces the scenario's (evaluate uses it)
        self.script = list(script) if script else scenario_script(scenario, seconds)
        for name, _seconds in self.script:
            if name not in ACTIVITIES:
                raise ConfigError(_("unknown simulated activity {name}").format(name=repr(name)))
        self.duration_s = None if loop else script_duration(self.script)
        self.rate_hz = rate_hz
        self.unit = units
        self.model = SimModel(mass_kg=mass_kg, noise_kg=noise_kg, seed=seed, realism=realism,
                              board=self.plate is not None)
        self.device = SimDevice(seed)
        self._twin = (mass_kg, noise_kg, seed, realism)   # the first run's calibration's user
        self.first_run = first_run
        self.loop = loop
        self.override: Activity | None = None
        self.feet_kg: tuple[float, ...] = ()    # the last frame's feet, in the foot model
        self.current_activity = self.script[0][0]
        super().__init__(url or f"sim://{scenario}", self._generate(), paced=paced, **kw)  # type: ignore[arg-type]

    follows_calibration = True

    def follow_calibration_step(self, step: str | None, cell_mass_kg: float | None = None
                                ) -> None:
        self.set_activity(None if step is None else calibration_activity(step, cell_mass_kg))

    def set_activity(self, what: str | Activity | None) -> None:
        """Make the simulated user do ``what`` now (a name or an Activity; None: the script)."""
        if isinstance(what, Activity):
            self.override = what
            self.current_activity = "calibration"
            return
        if what is not None and what not in ACTIVITIES:
            raise ConfigError(_("unknown simulated activity {name}").format(name=repr(what)))
        self.override = None if what is None else ACTIVITIES[what]
        if what is not None:
            self.current_activity = what

    def first_run_calibration(self) -> Calibration | None:
        """The first-run flow (a tare for raw codes, stand, the walk, the twists) as
        ``slipper-bridge calibrate`` runs it, done by this simulated user on a twin of these
        slippers (same seed, mass, noise and realism) as fast as it computes, at this source's
        rate: what its ``calibrate`` would write. None if a step fails (it should not)."""
        if not self.first_run:
            return None
        mass_kg, noise_kg, seed, realism = self._twin
        model = SimModel(mass_kg=mass_kg, noise_kg=noise_kg, seed=seed, realism=realism,
                         board=self.plate is not None)
        capture = CalibrationCapture(units=self.unit, countdown_s=FIRST_RUN_COUNTDOWN_S,
                                     layout=self.layout)
        dt = 1.0 / self.rate_hz
        n = 0
        limit = int(FIRST_RUN_LIMIT_S * self.rate_hz)
        while not (capture.done or capture.failed) and n < limit:
            what = calibration_activity(capture.step)
            act = what if isinstance(what, Activity) else ACTIVITIES[what]
            kg = model.sample(n * dt, act)
            capture.feed(self.device.encode(kg) if self.unit == UNIT_COUNTS
                         else self._cells(kg), n * dt)
            n += 1
        return capture.result

    def true_calibration(self) -> Calibration:
        """What a perfect calibration of these simulated slippers would store (for tests)."""
        from bridge.sources.sim_model import split_foot
        half = self.model.mass_kg / 2.0
        nl = [*split_foot(half, 0, 0, 0), *split_foot(half, 0, 0, 0)]
        return Calibration.from_standing(nl, note="simulated")

    def _cells(self, kg: list[float]) -> tuple[float, ...]:
        """What the device's cells read under the simulated feet (``kg``, the foot model)."""
        if self.plate is not None:
            return self.plate.from_feet(kg)
        if self.layout is SLIPPERS:
            return tuple(kg)
        return self.layout.from_feet(kg)

    def _activity_at(self) -> Iterator[tuple[str, float | None]]:
        script = itertools.cycle(self.script) if self.loop else iter(self.script)
        yield from script

    def _generate(self) -> Iterator[LoadFrame]:
        dt = 1.0 / self.rate_hz
        n = 0
        seg_end = 0.0
        for name, dur in self._activity_at():
            seg_end = float("inf") if dur is None else seg_end + dur
            while n * dt < seg_end - 1e-9:
                t = n * dt
                if self.override is not None:
                    act = self.override
                else:
                    self.current_activity = name
                    act = ACTIVITIES[name]
                kg = self.model.sample(t, act)
                self.feet_kg = tuple(kg)
                values = self.device.encode(kg) if self.unit == UNIT_COUNTS else self._cells(kg)
                yield LoadFrame(t_s=t, values=values, seq=n & 0xFFFF)
                n += 1


def _device(target: str) -> tuple[SensorLayout, str]:
    """``board`` or ``board/SCENARIO``: the board and the scenario; else the slippers."""
    head, _sep, rest = target.partition("/")
    if head == BOARD.name:
        return BOARD, rest or "tour"
    return SLIPPERS, target or "tour"


def describe_sim(url: SourceUrl) -> SourceInfo:
    """Simulated slippers (or a board): not the user's device; raw codes with
    ``units=counts``."""
    counts = url.params.get("units") == UNIT_COUNTS
    return SourceInfo(layout=_device(url.target)[0], device=False,
                      unit=UNIT_COUNTS if counts else UNIT_KG)


def open_sim(url: SourceUrl, **kw: Any) -> SimSource:
    layout, scenario = _device(url.target)
    kw.setdefault("layout", layout)
    seconds_raw = url.params.get("seconds")
    seconds = url.take_float("seconds", 0.0, 0.01, 1e7) if seconds_raw is not None else None
    src = SimSource(
        scenario=scenario,
        rate_hz=url.take_float("rate_hz", DEFAULT_RATE_HZ, 1.0, 2000.0),
        seconds=seconds,
        seed=url.take_int("seed", 1, 0, 2**31 - 1),
        noise_kg=url.take_float("noise_kg", 0.05, 0.0, 10.0),
        mass_kg=url.take_float("mass_kg", 70.0, 20.0, 250.0),
        units=url.take_choice("units", UNIT_KG, (UNIT_KG, UNIT_COUNTS)),
        paced=url.take_bool("paced", True),
        speed=url.take_float("speed", 1.0, 0.01, 1000.0),
        loop=url.take_bool("loop", False),
        first_run=url.take_bool("first_run", True),
        url=url.text,
        plate=(Plate(url.take_float("stance", USER_STANCE, 0.2, 1.0),
                     url.take_float("warp", SIM_WARP, 0.0, 1.0)) if layout.plate else None),
        realism=Realism(rollover=url.take_float("rollover", 0.0, 0.0, 3.0),
                        wobble=url.take_float("wobble", 0.0, 0.0, 0.5),
                        drift_kg_per_min=url.take_float("drift_kg_per_min", 0.0, 0.0, 10.0),
                        asymmetry=url.take_float("asymmetry", 0.0, -1.0, 1.0)),
        **kw,
    )
    url.reject_unused()
    return src
