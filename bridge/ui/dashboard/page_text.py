"""The dashboard page's own words, for the catalogue (issue 20).

The page (``static/index.html``, ``static/dashboard.js``) asks ``GET /api/i18n`` for these in
the browser's language and shows them in place of the English: an element with
``data-i18n="MESSAGE"`` gets its translation as text, ``t("MESSAGE", {name: value})`` in the
script fills in the named placeholders. Listing them here puts them in the gettext catalogue
with the rest of the bridge's messages; a test checks that every one the page uses is listed.
The texts the bridge itself sends (the state's summary, the outputs' states, the calibration's
instructions) come in the page's language too: the live channel asks for it (``?lang=``).
"""

from __future__ import annotations

from bridge.core.i18n import N_
from bridge.runtime.health import STATE_NAMES

PAGE_MESSAGES: tuple[str, ...] = (
    N_("slipper-bridge dashboard"),
    N_("Language"),
    N_("starting"),
    N_("connecting..."),
    N_("live"),
    N_("reconnecting..."),
    N_("Slippers"),
    N_("load per cell, centre of pressure"),
    N_("Right foot:"),
    N_("Left foot:"),
    N_("Total:"),
    N_("From above"),
    N_("feet, waist, heading, travel"),
    N_("Heading:"),
    N_("Travel:"),
    N_("Phase:"),
    N_("Locomotion sent"),
    N_("to {sink}"),
    N_("(no locomotion output)"),
    N_("Device and outputs"),
    N_("device"),
    N_("rate"),
    N_("frames"),
    N_("dropped / bad / CRC"),
    N_("Last 10 s"),
    N_("Loads (kg):"),
    N_("Centre of gravity (m):"),
    N_("Heading (deg)"),
    N_("down"),
    N_("up"),
    N_("waiting for the estimate (stand still)"),
    N_("{key}: '{value}' is not a number"),
    # the estimator's phase, shown as its id in English: both feet down, the right or the left
    # foot alone, or neither
    N_("double"),
    N_("right"),
    N_("left"),
    N_("air"),
    N_("Calibration"),
    N_("Stand by the slippers. The wizard tells you what to do at each step; the outputs "
       "pause while it runs."),
    N_("Not running."),
    N_("No calibration: start one."),
    N_("Start calibration"),
    N_("Your body mass (kg, optional)"),
    N_("Reference mass for each cell (kg; slippers with raw HX711 codes)"),
    N_("Retry this step"),
    N_("Cancel"),
    N_("Tuning"),
    N_("applies at once; Save writes the config file"),
    N_("Save to config file"),
    N_("estimator mode"),
    N_("COG x/z gain (m per cell load)"),
    N_("COG y gain (m per cell load)"),
    N_("waist gain WG (x, y, z)"),
    N_("foot gain FG (x, y, z)"),
    N_("largest turn theta_max (deg)"),
    N_("waist average (frames, paper)"),
    N_("walk speed for a full axis (m/s)"),
    N_("turn speed for a full axis (deg/s)"),
    N_("axis dead zone (0-1)"),
    N_("axis smoothing (s)"),
    N_("VRChat to send to"),
    N_("VRChats found"),
    N_("automatic: this PC's, else the newest"),
    N_("this PC"),
    N_("sending here"),
    N_("not seen"),
    N_("off (OSCQuery off, or the target given)"),
    N_("none found yet"),
    N_("not running"),
    N_("the bridge is not running (nothing for {seconds} s)"),
    N_("config: {file}"),
    N_("applied: {key} (not saved yet)"),
    N_("saved {keys} to {file}"),
    N_("saved {keys} to {file} (old file: {backup})"),
    N_("nothing to save"),
    *STATE_NAMES.values(),
)
