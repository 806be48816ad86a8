"""Issue 30, part 5: one estimator interface, one home for every knob. Both modes are an
``Estimator``; nothing outside the estimator types against a mode's class; the config's
defaults are the components' own; the improved mode's parameters are reachable from the config;
no setting is silently ignored; research reads the estimator through ``observe()``."""

import ast
from dataclasses import fields
from pathlib import Path

import pytest

from bridge.config import defaults, load_config, with_overrides
from bridge.config.schema import AUTO_LEVEL, improved_params
from bridge.core.calibration import Calibration
from bridge.core.errors import ConfigError
from bridge.estimator import ESTIMATORS, MODES, Estimator, ImprovedParams, create_estimator
from bridge.estimator.contact import ContactParams
from bridge.estimator.params import COG_XZ_M_PER_CELL, COG_Y_M_PER_CELL, EstimatorParams
from bridge.runtime.app import build_session
from bridge.sinks.locomotion import LocomotionParams

ROOT = Path(__file__).resolve().parents[1]
CAL = Calibration.from_standing([8.75] * 8)


@pytest.mark.parametrize("mode", MODES)
def test_every_mode_is_an_estimator(mode):
    est = create_estimator(CAL, mode)
    assert isinstance(est, Estimator) and est.mode == mode
    rig = est.step([8.75] * 8, 0.0)
    assert rig.t_s == 0.0 and isinstance(est.observe(), dict)


def test_nothing_outside_the_estimator_types_against_a_modes_class():
    for path in (ROOT / "bridge").rglob("*.py"):
        if path.parent.name == "estimator":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
        names |= {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                  for a in n.names}
        assert "PaperEstimator" not in names, path


def test_the_configs_defaults_are_the_components_own():
    cfg = defaults()
    est, base = cfg.estimator, EstimatorParams()
    assert (est.cog_xz_m_per_cell, est.cog_y_m_per_cell) == (COG_XZ_M_PER_CELL,
                                                             COG_Y_M_PER_CELL)
    for key in ("waist_gain", "foot_step_gain", "ma_window_frames", "theta_max_deg",
                "stance_width_m", "max_foot_lift_m"):
        value = getattr(est, key)
        assert (tuple(value) if isinstance(value, list) else value) == getattr(base, key), key
    loco = LocomotionParams()
    assert cfg.locomotion.params() == loco
    # every ImprovedParams field is a key, with its own default (a None level is 0: auto)
    assert ImprovedParams(**improved_params(cfg.improved)) == ImprovedParams()
    for f in fields(ImprovedParams):
        value = getattr(cfg.improved, f.name)
        assert value == (AUTO_LEVEL if f.default is None else f.default), f.name


def _session(tmp_path, text):
    path = tmp_path / "config.toml"
    path.write_text('version = 4\n[source]\nurl = "sim://step?seconds=1&paced=0"\n' + text)
    cfg = with_overrides(load_config(path), oscquery={"enabled": False},
                         poses={"openvr": "off", "vrchat": False}, vrchat={"enabled": False})
    return build_session(cfg)


def test_the_improved_modes_keys_reach_the_estimator(tmp_path):
    session = _session(tmp_path, "[improved]\nturn_gain = 0.85\ntwist_on = 0.02\n"
                                 "twist_off = 0.01\n")
    try:
        est = session.service.estimator
        assert est.improved.turn_gain == 0.85
        assert est.improved.twist_on == 0.02 and est.improved.change_on is None
        assert est.observe()["twist_levels"] == (0.02, 0.01)
    finally:
        session.close()


def test_an_improved_level_off_above_its_on_is_one_line(tmp_path):
    path = tmp_path / "config.toml"
    path.write_text("version = 4\n[improved]\nlean_on = 0.05\nlean_off = 0.1\n")
    with pytest.raises(ConfigError, match=r"\[improved\]: improved: need 0 <= lean_off < lean_on"):
        load_config(path)


def test_no_setting_is_silently_ignored(tmp_path):
    # the paper's contact (a share of each foot's standing load, with a dwell) is not the
    # improved mode's: given to it, it says so
    with pytest.raises(ConfigError, match="contact_on"):
        create_estimator(CAL, "improved", EstimatorParams.defaults_for(
            CAL.standing_kg, contact=ContactParams(0.5, 0.3, 0.05)))
    # the paper's mode has no parameters of its own
    with pytest.raises(ConfigError, match="paper mode has no parameters"):
        create_estimator(CAL, "paper", mode_params={"turn_gain": 1.0})
    # a config key the mode does not read is a warning when the run starts
    session = _session(tmp_path, "[estimator]\nma_window_frames = 50\n")
    try:
        assert any("estimator.ma_window_frames = 50 is not used by the improved mode" in n
                   for n in session.notes)
    finally:
        session.close()
    assert ESTIMATORS["paper"].unused_params == ()


def test_observe_says_what_the_improved_mode_read():
    from bridge.sources.sim import SimSource

    src = SimSource("turn_right", seconds=4, paced=False, seed=2)
    est = create_estimator(src.first_run_calibration())
    seen = []
    while (f := src.read()) is not None:
        est.step(f.values, f.t_s)
        seen.append(est.observe())
    assert seen[0]["standing"] and not seen[-1]["standing"]
    assert any(s["turning"] for s in seen) and all(s["may_turn"] for s in seen)
    assert max(s["twist"] for s in seen) > seen[-1]["twist_levels"][0]
    assert any(s["change_r"] is not None for s in seen)


def test_an_improved_level_from_the_environment_is_checked_too(isolated_config):
    """The environment, the flags and the dashboard's settings reach [improved] as a file
    does: a level off above its on is one line, not a traceback when the estimator starts."""
    from bridge.config import resolve

    with pytest.raises(ConfigError, match=r"\[improved\]: improved: need 0 <= lean_off"):
        resolve(None, environ={"SLIPPER_BRIDGE_IMPROVED_LEAN_OFF": "0.5"})
    cfg = resolve(None, environ={"SLIPPER_BRIDGE_IMPROVED_TURN_GAIN": "1.2"})
    assert cfg.improved.turn_gain == 1.2
