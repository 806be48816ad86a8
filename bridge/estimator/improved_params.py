"""The improved mode's parameters (``ImprovedParams``, the config's ``[improved]``) and the
population prior it starts from (``prior.json``, fitted offline on real walks by
tools/fit_prior.py). docs/algorithm.md gives the measurement behind every default."""

from __future__ import annotations

import dataclasses
import functools
import json
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

from bridge.core.i18n import N_

PRIOR_FILE = "prior.json"


@dataclass(frozen=True, slots=True)
class Prior:
    """What real walking taught offline (tools/fit_prior.py on the tune fold)."""

    twist_on: float         # cross-foot pair twist (d/F) that starts a turn ...
    twist_off: float        # ... and below which it ends
    side_on: float          # sideways lean (both feet, both pairs) that starts travel ...
    side_off: float         # ... and ends it
    change_on: float        # a change of the cross-foot pair twist from the recent stances
    change_off: float       # that starts a turn, and below which it ends
    fitted_on: tuple[str, ...]


@functools.cache
def population_prior() -> Prior:
    """The prior shipped beside this module as data (``prior.json``)."""
    text = resources.files("bridge.estimator").joinpath(PRIOR_FILE).read_text(encoding="utf-8")
    d = json.loads(text)
    return Prior(twist_on=float(d["twist_on"]), twist_off=float(d["twist_off"]),
                 side_on=float(d["side_on"]), side_off=float(d["side_off"]),
                 change_on=float(d["change_on"]), change_off=float(d["change_off"]),
                 fitted_on=tuple(d["fitted_on"]))


# What a balance board's readings need, fitted on the tune fold of the real walks read through
# a board (studies/board_levels.py; docs/algorithm.md, "On a balance board"): its twist is the
# feet's fore-aft balances, which a real walk's stances scatter far more than a slipper's pairs,
# and its sideways lean the body's centre of pressure over a stride, which wanders more than
# the pairs' balance within the feet.
BOARD_TWIST_ON = 0.08   # no tune walk turned at 0.07 (38.7 deg/min at 0.06), and 0.01 margin
BOARD_SIDE_ON = 0.54    # the largest 90th percentile of |u| over the tune walks (GaPt07_01)


def board_prior(prior: Prior) -> Prior:
    """``prior`` for a balance board: the board's own levels, each ending where the slippers'
    do in proportion."""
    return dataclasses.replace(
        prior, twist_on=BOARD_TWIST_ON, twist_off=BOARD_TWIST_ON * prior.twist_off / prior.twist_on,
        side_on=BOARD_SIDE_ON, side_off=BOARD_SIDE_ON * prior.side_off / prior.side_on)


def _p(default: Any, doc: str) -> Any:
    """A field with its one line of doc (the config's comment for the key)."""
    return field(default=default, metadata={"doc": doc})


@dataclass(frozen=True, slots=True)
class ImprovedParams:
    """What the improved mode adds to the paper's parameters (docs/algorithm.md). Each field's
    doc is the config's comment for its [improved] key."""

    # contact: the foot's total against shares of the body weight (calibrated standing total)
    contact_on: float = _p(0.11, N_("a foot is down above this share of the body weight"))
    contact_off: float = _p(0.09, N_("... and up again below this share"))
    # readings
    min_load_fraction: float = _p(0.25, N_("a foot's signals count above this share of its "
                                           "standing load"))
    hold_tau_s: float = _p(0.05, N_("low-pass of the reading while standing, s"))
    first_tau_s: float = _p(0.02, N_("low-pass of the lean standing and on the first step, s"))
    settle: float = _p(0.3, N_("a stance's pairs speak for it once it carried this share of "
                               "the last one's load"))
    first_stance_s: float = _p(0.4, N_("before any stance ended: that load, as seconds at "
                                       "standing"))
    standing_s: float = _p(0.6, N_("both feet down this long after a lift-off: standing, s"))
    min_stance_s: float = _p(0.15, N_("a shorter stance is not a step to learn from, s"))
    max_stance_s: float = _p(2.5, N_("... nor a longer one, s"))
    # learning the walking neutral, per step: what the feet do differently is each foot's own
    differ_rate: float = _p(0.4, N_("how fast each foot's walking neutral learns what the "
                                    "feet do differently (after a plain mean of the first "
                                    "steps)"))
    prior_steps: int = _p(1, N_("steps the neutral counts as learned before the first one, "
                                "without a walk calibration"))
    recent_rate: float = _p(0.3, N_("how fast a foot's recent stances (what a turn's start is "
                                    "read against) follow it"))
    # turning: a calibrated walk's own noise, else the prior's levels (None)
    twist_on: float | None = _p(None, N_("the twist both feet agree on (d/F) that starts a "
                                         "turn"))
    twist_off: float | None = _p(None, N_("... and below which it ends"))
    change_on: float | None = _p(None, N_("its change from the recent stances that starts "
                                          "one"))
    change_off: float | None = _p(None, N_("... and below which it ends"))
    noise_on: float = _p(4.0, N_("with a walk calibration, twist_on is this many times its "
                                 "twist noise ..."))
    twist_floor: float = _p(0.006, N_("... and at least this (at most the prior's level)"))
    turn_gain: float = _p(1.7, N_("a turn per step, against the paper's eq. 16"))
    max_turn_deg_s: float = _p(120.0, N_("top speed of turning, deg/s: a step turns at most "
                                         "this times the time since the step before"))
    let_go_share: float = _p(0.5, N_("a turn or a step goes on while the support foot's "
                                      "twist or lean keeps this share of its level (a let-go "
                                      "decays)"))
    # stepping
    lean_on: float = _p(0.10, N_("fore-aft lean (half-foot units) that starts travel"))
    lean_off: float = _p(0.05, N_("... and ends it"))
    side_on: float | None = _p(None, N_("sideways lean that starts travel"))
    side_off: float | None = _p(None, N_("... and ends it"))
    swing_speed_m_s: float = _p(6.0, N_("a swinging foot moves towards its step at most this "
                                        "fast, m/s"))
    # waist
    waist_tau_s: float = _p(0.08, N_("low-pass of the waist's lean, s"))
    # without a walk calibration, turn on the population prior's levels anyway (research:
    # the held-out rows of issue 16 measured that; a user's run never does, issue 30)
    turn_without_walk: bool = _p(False, N_("turn on the population prior's levels without a "
                                           "walk calibration (research; a twist may then be "
                                           "missed or start late)"))

    def __post_init__(self) -> None:
        if (self.twist_on is not None and self.twist_off is not None
                and not 0 <= self.twist_off < self.twist_on):
            raise ValueError("improved: need 0 <= twist_off < twist_on")
        if not 0 <= self.lean_off < self.lean_on:
            raise ValueError("improved: need 0 <= lean_off < lean_on")
        if (self.side_on is not None and self.side_off is not None
                and not 0 <= self.side_off < self.side_on):
            raise ValueError("improved: need 0 <= side_off < side_on")
        if not 0 <= self.contact_off < self.contact_on:
            raise ValueError("improved: need 0 <= contact_off < contact_on")
        if min(self.hold_tau_s, self.first_tau_s, self.waist_tau_s) < 0:
            raise ValueError("improved: time constants must be >= 0")
        if not 0 <= self.differ_rate <= 1:
            raise ValueError("improved: need 0 <= differ_rate <= 1")
        if not self.max_turn_deg_s > 0:
            raise ValueError("improved: need max_turn_deg_s > 0")
        if not 0 <= self.let_go_share < 1:
            raise ValueError("improved: need 0 <= let_go_share < 1")
        if not self.swing_speed_m_s > 0:
            raise ValueError("improved: need swing_speed_m_s > 0")
