"""The calibration's steps as the user meets them: their ids, names and instructions, the
per-cell scale steps, the sentences a twist check fails with, and the capture's phases."""

from __future__ import annotations

from bridge.core.i18n import N_

STEP_TARE = "tare"
STEP_STAND = "stand"
STEP_TWIST_RIGHT = "twist_right"
STEP_TWIST_LEFT = "twist_left"
STEP_WALK = "step_in_place"

INSTRUCTIONS = {
    STEP_TARE: N_("Step off both slippers and leave them empty on the floor."),
    STEP_STAND: N_("Stand still on both slippers, weight even on both feet."),
    STEP_TWIST_RIGHT: N_("Keep both feet down and twist your body to the right as far as is "
                         "comfortable; hold it."),
    STEP_TWIST_LEFT: N_("Keep both feet down and twist your body to the left as far as is "
                        "comfortable; hold it."),
    STEP_WALK: N_("Walk in place at your usual pace, as if walking forward, facing straight "
                  "ahead: lift each foot clear, do not turn or lean."),
}
# each step's name as the user reads it (in English, the step's own name, as always)
STEP_NAMES = {STEP_TARE: N_("tare"), STEP_STAND: N_("stand"),
              STEP_TWIST_RIGHT: N_("twist_right"), STEP_TWIST_LEFT: N_("twist_left"),
              STEP_WALK: N_("step_in_place")}
SCALE_PREFIX = "scale_"   # scale_0 .. scale_7: the reference mass over cell k


def scale_step(k: int) -> str:
    return f"{SCALE_PREFIX}{k}"


def scale_cell(step: str) -> int | None:
    """The cell a scale step is about (None for other steps)."""
    return int(step[len(SCALE_PREFIX):]) if step.startswith(SCALE_PREFIX) else None


# (right foot?, twisting right?, the wrong sign?) -> the whole sentence
TWIST_MESSAGES = {
    (True, True, False): N_("the right slipper barely registered the right twist "
                           "({kg:+.2f} kg); twist further and hold it"),
    (True, True, True): N_("the right slipper barely registered the right twist "
                          "({kg:+.2f} kg); the reading has the wrong sign: are the "
                          "slippers swapped?"),
    (True, False, False): N_("the right slipper barely registered the left twist "
                            "({kg:+.2f} kg); twist further and hold it"),
    (True, False, True): N_("the right slipper barely registered the left twist "
                           "({kg:+.2f} kg); the reading has the wrong sign: are the "
                           "slippers swapped?"),
    (False, True, False): N_("the left slipper barely registered the right twist "
                            "({kg:+.2f} kg); twist further and hold it"),
    (False, True, True): N_("the left slipper barely registered the right twist "
                           "({kg:+.2f} kg); the reading has the wrong sign: are the "
                           "slippers swapped?"),
    (False, False, False): N_("the left slipper barely registered the left twist "
                             "({kg:+.2f} kg); twist further and hold it"),
    (False, False, True): N_("the left slipper barely registered the left twist "
                            "({kg:+.2f} kg); the reading has the wrong sign: are the "
                            "slippers swapped?"),
}

# a board that hid a twist with both feet down (a right twist?)
BOARD_TWIST_HIDDEN = {
    True: N_("the board hid most of the right twist with both feet down (a stiff board); its "
             "default size is used, and turning while stepping reads whole stances, which any "
             "board shows"),
    False: N_("the board hid most of the left twist with both feet down (a stiff board); its "
              "default size is used, and turning while stepping reads whole stances, which "
              "any board shows"),
}
# a board's twist read the wrong way on a foot (right foot?, a right twist?)
BOARD_TWIST_WRONG = {
    (True, True): N_("the right foot moved towards its toes in the right twist ({kg:+.2f} "
                     "kg), the wrong way: do you stand the other way round on the board "
                     "(board://?turned=1)?"),
    (False, True): N_("the left foot moved towards its heel in the right twist ({kg:+.2f} "
                      "kg), the wrong way: do you stand the other way round on the board "
                      "(board://?turned=1)?"),
    (True, False): N_("the right foot moved towards its heel in the left twist ({kg:+.2f} "
                      "kg), the wrong way: do you stand the other way round on the board "
                      "(board://?turned=1)?"),
    (False, False): N_("the left foot moved towards its toes in the left twist ({kg:+.2f} "
                       "kg), the wrong way: do you stand the other way round on the board "
                       "(board://?turned=1)?"),
}

PHASE_COUNTDOWN = "countdown"
PHASE_CAPTURING = "capturing"
PHASE_FAILED = "failed"
PHASE_DONE = "done"
