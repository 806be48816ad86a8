"""The TOML configuration: values reach the bridge, mistakes name the file, the key, the problem."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from bridge.config import defaults, load_config, with_overrides
from bridge.core.errors import ConfigError
from bridge.devtools.mock_vrchat import MockVRChat
from bridge.runtime.app import build_session
from tests.helpers import wait_for


def write(tmp_path, text):
    p = tmp_path / "bridge.toml"
    p.write_text(text)
    return p


def test_defaults():
    cfg = defaults()
    assert cfg.vrchat.port == 0 and cfg.vrchat.mode == "input"   # 0: 9000 or discovered
    assert cfg.vrchat.tracker_ids == [1, 2, 3]
    assert cfg.oscquery.interfaces == "all"   # VRChat does not hear loopback (issue 17)


def test_file_values_reach_the_vrchat_sink(tmp_path):
    with MockVRChat("127.0.0.1", 0) as mock:
        p = write(tmp_path, f"""
[source]
url = "sim://walk_forward?seconds=1&paced=0"

[sinks.vrchat]
host = "127.0.0.1"
port = {mock.port}
tracker_ids = [4, 5, 6]
head_yaw = "off"

[locomotion]
walk_speed_mps = 0.5

[oscquery]
enabled = false

[poses]
vrchat = false
openvr = "off"
""")
        cfg = load_config(p)
        session = build_session(cfg)
        assert session.output("vrchat").target == f"127.0.0.1:{mock.port}"
        assert session.output("vrchat").locomotion.params.walk_speed_mps == 0.5
        session.run()
        wait_for(lambda: mock.last("/tracking/trackers/4/position") is not None, 10,
                 "VRChat to receive tracker 4")
        assert "/tracking/trackers/1/position" not in mock.stats
        assert "/tracking/trackers/head/rotation" not in mock.stats


@pytest.mark.parametrize(("text", "words"), [
    ("[sinks.vrchat]\nport = 70000\n", "sinks.vrchat.port: 70000 is not a port"),
    ("[sinks.vrchat]\nport = \"9000\"\n", "sinks.vrchat.port: '9000' is not a whole number"),
    ("[sinks.vrchat]\nprot = 9000\n", "sinks.vrchat.prot: unknown key"),
    ("[sinks.vrchat]\nmode = \"teleport\"\n",
     "sinks.vrchat.mode: 'teleport'; choose one of input, travel"),
    ("[sinks.vrchat]\ntracker_ids = [1, 1, 2]\n", "sinks.vrchat.tracker_ids"),
    ("[sinks.vrchat]\nrate_hz = -1\n", "sinks.vrchat.rate_hz: -1.0 must not be negative"),
    ("[sinks.vrchat]\nenabled = 1\n", "sinks.vrchat.enabled: 1 is not true or false"),
    ("[sinks.vmt]\nhost = 127\n", "sinks.vmt.host: 127 is not a string"),
    ("[sinks.vmc]\nport = 0.5\n", "sinks.vmc.port: 0.5 is not a whole number"),
    ("[sinks.vrchatt]\nport = 1\n", "sinks.vrchatt: unknown sink (known: vrchat, vmt, vmc"),
    ("version = 3\n[body]\nhead_offset_m = [0, 2, 0]\n",
     "body.head_offset_m: expected three numbers in metres"),
    ("[sinks.vrchat]\nhead_yaw = \"spin\"\n", "sinks.vrchat.head_yaw: 'spin'; choose one of"),
    ("[sinks.vmt]\nframe = \"steam\"\n", "sinks.vmt.frame: 'steam'; choose one of unity"),
    ("[sinks.vmt]\nlisten_port = 70000\n", "sinks.vmt.listen_port: 70000 is not a port (0-65535"),
    ("[sinks.vmt]\nindices = [0, 1, 99]\n", "sinks.vmt.indices: [0, 1, 99]: three different"),
    ("[sinks.vmc]\nfeet_bones = \"no\"\n", "sinks.vmc.feet_bones: 'no' is not true or false"),
    ("[poses]\nstale_s = 0\n", "poses.stale_s: 0.0 must be greater than 0"),
    ("[oscquery]\nreceive_port = -1\n", "oscquery.receive_port: -1 is not a port (0-65535"),
    ("sinks = 3\n", "[sinks] must be a table"),
    ("version = 3\n[body]\nheight_m = 17.0\n", "body.height_m: 17.0 m is not a plausible"),
    ("[estimator]\nmode = \"magic\"\n", "estimator.mode: 'magic'; choose one of"),
    ("[estimator]\nwaist_gain = [1, 1]\n", "estimator.waist_gain: expected three gains"),
    ("[estimator]\nfoot_step_gain = [10, 1, 1000]\n", "estimator.foot_step_gain"),
    ("[estimator]\ncog_xz_m_per_cell = 0\n", "estimator.cog_xz_m_per_cell: 0.0 m is outside"),
    ("[estimator]\nma_window_frames = 0\n", "estimator.ma_window_frames: 0 is outside 1-1000"),
    ("[estimator]\ntheta_max_deg = nan\n", "estimator.theta_max_deg: nan is not a finite"),
    ("[source]\ncalibration = false\n", "source.calibration: False is not a string"),
    ("[locomotion]\ndead_zone = 1.5\n", "locomotion.dead_zone"),
    ("[locomotion]\nwalk_speed_mps = 0\n", "locomotion.walk_speed_mps: 0.0 must be greater"),
    ("[oscquery]\nenabled = \"yes\"\n", "oscquery.enabled: 'yes' is not true or false"),
    ("[oscquery]\ninterfaces = \"wifi\"\n", "oscquery.interfaces: 'wifi'; choose one of"),
    ("[poses]\nopenvr = \"maybe\"\n", "poses.openvr: 'maybe'; choose one of auto, on, off"),
    ("[sinks.vrchat\nport = 1\n", "not valid TOML"),
    ("[telemetry]\nport = 1\n", "[telemetry]: unknown section"),
    ("estimator = 3\n", "[estimator] must be a table"),
    ("version = 2\n[vrchat]\nport = 1\n", "[vrchat]: unknown section (known: source"),
])
def test_mistakes_name_the_file_and_key(tmp_path, text, words):
    p = write(tmp_path, text if text.startswith("version") else "version = 2\n" + text)
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert str(e.value).startswith(str(p)) and words in str(e.value)


def test_flags_override_the_file(tmp_path):
    p = write(tmp_path, "version = 3\n[sinks.vrchat]\nmode = \"travel\"\n[body]\nheight_m = 1.6\n")
    cfg = with_overrides(load_config(p), vrchat={"mode": "input"}, body={"height_m": None})
    assert cfg.vrchat.mode == "input" and cfg.body.height_m == 1.6
    with pytest.raises(ConfigError, match="--body-height-m"):
        with_overrides(cfg, body={"height_m": 9.0})


def test_config_is_never_evaluated(tmp_path):
    p = write(tmp_path, '[source]\nurl = "__import__(\'os\').system(\'false\')"\n')
    cfg = load_config(p)
    assert cfg.source.url.startswith("__import__")      # just a string...
    with pytest.raises(ConfigError, match="cannot open the serial port"):
        build_session(cfg)                # ...taken for a serial port name, which does not exist


def test_round_trip_through_the_written_file(tmp_path):
    from bridge.config import to_toml

    cfg = with_overrides(load_config(Path(__file__).parents[1] / "docs" / "examples"
                                     / "chilloutvr-input.toml"),
                         vrchat={"port": 9123, "tracker_ids": [4, 5, 6]},
                         vmc={"enabled": True, "target": "marionette"})
    p = tmp_path / "out.toml"
    p.write_text(to_toml(cfg))
    back = load_config(p)
    assert replace(back, path="") == replace(cfg, path="")


def test_precedence_flags_env_file_defaults(tmp_path, isolated_config):
    from bridge.config import resolve

    (isolated_config / "config.toml").write_text(
        "version = 2\n[sinks.vrchat]\nport = 9001\nmode = \"travel\"\n")
    env = {"SLIPPER_BRIDGE_SINKS_VRCHAT_PORT": "9002", "SLIPPER_BRIDGE_POSES_VRCHAT": "false",
           "SLIPPER_BRIDGE_SINKS_VRCHAT_TRACKER_IDS": "[6, 7, 8]"}
    cfg = resolve(None, {"vrchat": {"port": 9003}}, environ=env)
    assert cfg.vrchat.port == 9003                      # the flag wins
    assert cfg.poses.vrchat is False                    # the environment over the default
    assert cfg.vrchat.tracker_ids == [6, 7, 8]
    assert cfg.vrchat.mode == "travel"                  # the user's file over the default
    assert resolve(None, environ=env).vrchat.port == 9002
    assert resolve(None, environ={}).vrchat.port == 9001
    with pytest.raises(ConfigError, match=r"SLIPPER_BRIDGE_SINKS_VRCHAT_PORT: 'x' is not a "
                                          r"valid sinks\.vrchat\.port"):
        resolve(None, environ={"SLIPPER_BRIDGE_SINKS_VRCHAT_PORT": "x"})
    with pytest.raises(ConfigError, match=r"SLIPPER_BRIDGE_SINKS_VRCHAT_.*70000 is not a port"):
        resolve(None, environ={"SLIPPER_BRIDGE_SINKS_VRCHAT_PORT": "70000"})
    with pytest.raises(ConfigError, match="SLIPPER_BRIDGE_ESTIMATOR_WAIST_GAIN: '1,2,3' is not"):
        resolve(None, environ={"SLIPPER_BRIDGE_ESTIMATOR_WAIST_GAIN": "1,2,3"})   # not JSON


@pytest.mark.parametrize(("text", "words"), [
    ("version = 99\n", "version 99 is newer than this slipper-bridge reads"),
    ("version = 0\n", "version: 0 is not a configuration version"),
    ("version = \"1\"\n", "is not a configuration version"),
    ("version = true\n", "version: True is not a configuration version"),
    ("version = 1\nvrchat = 5\n", "[sinks.vrchat] must be a table"),
    ("version = 1\n[[endpoint]]\nport = 99999\n", "sinks.endpoint[0].port: 99999 is not a port"),
])
def test_versions(tmp_path, text, words):
    p = write(tmp_path, text)
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert words in str(e.value)
    assert load_config(write(tmp_path, "version = 1\n")).vrchat.port == 0
    assert load_config(write(tmp_path, "[vrchat]\nport = 9005\n")).vrchat.port == 9005  # v1


V1_FILE = """# written for slipper-bridge 0.1 (configuration version 1)
version = 1
[source]
url = "sim://stand"
[vrchat]
port = 9010
tracker_ids = [4, 5, 6]
[vmt]
enabled = true
indices = [3, 4, 5]
[vmc]
enabled = true
target = "marionette"
[[endpoint]]
name = "cvr"
port = 9020
[[endpoint.value]]
address = "/input/Vertical"
source = "axes.vertical"
[locomotion]
dead_zone = 0.2
"""

V2_FILE = """version = 2
[source]
url = "sim://stand"
[sinks.vrchat]
port = 9010
tracker_ids = [4, 5, 6]
[sinks.vmt]
enabled = true
indices = [3, 4, 5]
[sinks.vmc]
enabled = true
target = "marionette"
[[sinks.endpoint]]
name = "cvr"
port = 9020
[[sinks.endpoint.value]]
address = "/input/Vertical"
source = "axes.vertical"
[locomotion]
dead_zone = 0.2
"""


def test_a_version_1_file_migrates_to_version_2(tmp_path):
    old = load_config(write(tmp_path, V1_FILE))
    new = load_config(write(tmp_path, V2_FILE))
    assert replace(old, path="") == replace(new, path="")
    assert old.vrchat.port == 9010 and old.vmt.indices == [3, 4, 5]
    assert old.vmc.target == "marionette" and old.endpoints[0].port == 9020
    # a mistake in an old file is still named where the user wrote it... in version 2 terms
    with pytest.raises(ConfigError, match=r"sinks\.vrchat\.port: 70000 is not a port"):
        load_config(write(tmp_path, "version = 1\n[vrchat]\nport = 70000\n"))
    with pytest.raises(ConfigError, match=r"\[sinks\] is a version 2 table"):
        load_config(write(tmp_path, "version = 1\n[vrchat]\nport = 1\n[sinks.vmt]\n"))


# a version 2 file whose body keys are where version 2 had them, each with the user's comment
V2_BODY = """version = 2   # mine
[estimator]
mode = "improved"
height_m = 1.62   # me, in socks
[sinks.vrchat]
port = 9010
foot_tracker_height_m = 0.1   # trackers on my shins
head_offset_m = [0.0, -0.12, -0.07]
"""


def test_version_2_body_keys_are_read_into_body(tmp_path):
    cfg = load_config(write(tmp_path, V2_BODY))
    assert (cfg.body.height_m, cfg.body.foot_tracker_height_m) == (1.62, 0.1)
    assert cfg.body.head_offset_m == [0.0, -0.12, -0.07]
    assert cfg.estimator.mode == "improved" and cfg.vrchat.port == 9010
    # a version 2 file that already has [body] is neither version: one line says what to do
    with pytest.raises(ConfigError, match=r"\[body\] is a version 3 table"):
        load_config(write(tmp_path, V2_BODY + "[body]\nheight_m = 1.7\n"))


def _config_upgrade():
    """``slipper-bridge config upgrade`` on the user's (the isolated) config file."""
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "bridge", "config", "upgrade"],
                          capture_output=True, text=True, timeout=60)


def test_config_upgrade_of_version_2_keeps_the_comments(isolated_config):
    path = isolated_config / "config.toml"
    path.write_text(V2_BODY)
    before = load_config(path)
    r = _config_upgrade()
    assert r.returncode == 0 and "from version 2 to 4 in place" in r.stdout, r.stderr
    assert (isolated_config / "config.toml.v2.bak").read_text() == V2_BODY
    text = path.read_text()
    assert text.startswith("version = 4   # mine\n")
    for kept in ("height_m = 1.62   # me, in socks", "foot_tracker_height_m = 0.1   # trackers"):
        assert kept in text.split("[body]")[1], text
    assert replace(load_config(path), path="") == replace(before, path="")


def test_config_upgrade_rewrites_an_old_file(isolated_config):
    path = isolated_config / "config.toml"
    path.write_text(V1_FILE)
    before = load_config(path)
    r = _config_upgrade()
    assert r.returncode == 0, r.stderr
    assert "from version 1 to 4" in r.stdout
    backup = isolated_config / "config.toml.v1.bak"
    assert backup.read_text() == V1_FILE                 # nothing lost
    text = path.read_text()
    assert "version = 4" in text and "[sinks.vrchat]" in text and "[vrchat]" not in text
    assert replace(load_config(path), path="") == replace(before, path="")
    r = _config_upgrade()
    assert r.returncode == 0 and "already version 4" in r.stdout


def test_config_init_chooses_the_improved_estimator(isolated_config):
    r = subprocess.run([sys.executable, "-m", "bridge", "config", "init"], capture_output=True,
                       text=True, timeout=60, env=dict(os.environ, SLIPPER_BRIDGE_UI_LANGUAGE="en"))
    assert r.returncode == 0, r.stderr
    path = isolated_config / "config.toml"
    assert 'mode = "improved"' in path.read_text()
    assert load_config(path).estimator.mode == "improved"


@pytest.mark.parametrize(("named", "mode"), [("", "improved"), ('mode = "paper"\n', "paper"),
                                             ('mode = "improved"\n', "improved")])
def test_config_upgrade_moves_a_file_that_never_chose_a_mode_to_improved(isolated_config,
                                                                         named, mode):
    """Issue 30: version 3 gave a file that names no mode "paper"; version 4 gives it
    "improved". A file that names "paper" keeps it, and the upgrade says so once."""
    path = isolated_config / "config.toml"
    path.write_text("version = 3\n[estimator]\n" + named + "theta_max_deg = 80.0\n")
    r = _config_upgrade()
    assert r.returncode == 0, r.stderr
    assert load_config(path).estimator.mode == mode
    assert load_config(path).estimator.theta_max_deg == 80.0
    told = r.stdout.count('mode = "paper" is kept')
    assert told == (1 if mode == "paper" and named else 0), r.stdout
    r = _config_upgrade()            # once: the file is version 4 now
    assert "already version 4" in r.stdout and "is kept" not in r.stdout


def test_estimator_keys_reach_the_estimator(tmp_path):
    """The [estimator] gains are per one cell's standing load: doubling cog_xz_m_per_cell
    doubles the estimator's AllG and G for the same user."""
    def params(text):
        cfg = with_overrides(load_config(write(tmp_path, "version = 2\n" + text)),
                             oscquery={"enabled": False}, poses={"openvr": "off",
                                                                 "vrchat": False},
                             vrchat={"enabled": False})
        from bridge.core.calibration import Calibration

        cal = Calibration.from_standing([8.75] * 8)
        session = build_session(cfg, calibration=cal)
        try:
            return session.service.estimator.params
        finally:
            session.close()

    base = params('[source]\nurl = "sim://stand"\n')
    tuned = params('[source]\nurl = "sim://stand"\n[estimator]\ncog_xz_m_per_cell = 0.10\n'
                   'waist_gain = [0.5, 1, 0.5]\nma_window_frames = 50\n')
    assert tuned.all_gain[0] == pytest.approx(2 * base.all_gain[0])
    assert tuned.foot_gain[2] == pytest.approx(2 * base.foot_gain[2])
    assert tuned.all_gain[1] == pytest.approx(base.all_gain[1])      # y untouched
    assert tuned.waist_gain == (0.5, 1.0, 0.5) and tuned.ma_window_frames == 50


def test_calibration_file_from_the_config(tmp_path):
    """source.calibration names the file a run uses; a wrong one is a one-line error."""
    import subprocess
    import sys

    from bridge.core.calibration import Calibration, save_calibration

    cal = tmp_path / "mine.json"
    save_calibration(Calibration.from_standing([10.0] * 8), cal)
    conf = write(tmp_path, f'version = 2\n[source]\nurl = "sim://stand"\ncalibration = '
                           f'"{cal.as_posix()}"\n[sinks.vrchat]\nenabled = false\n'
                           '[oscquery]\nenabled = false\n[poses]\nvrchat = false\n'
                           'openvr = "off"\n')
    r = subprocess.run([sys.executable, "-m", "bridge", "run", "--config", str(conf),
                        "--seconds", "0.5"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "no estimate was made" not in r.stderr        # no baseline needed: the file's used
    conf.write_text(conf.read_text().replace(cal.as_posix(), (tmp_path / "none.json")
                                             .as_posix()))
    r = subprocess.run([sys.executable, "-m", "bridge", "run", "--config", str(conf),
                        "--seconds", "0.5"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "none.json" in r.stderr


def test_config_commands(isolated_config):
    import subprocess
    import sys

    def run(*args):
        return subprocess.run([sys.executable, "-m", "bridge", "config", *args],
                              capture_output=True, text=True, timeout=60)

    assert run("path").stdout.strip() == str(isolated_config / "config.toml")
    r = run("init")
    assert r.returncode == 0 and (isolated_config / "config.toml").exists()
    r = run("init")
    assert r.returncode == 2 and "is already there; --force replaces it" in r.stderr
    assert run("validate").stdout.strip().endswith("valid")
    (isolated_config / "config.toml").write_text("version = 2\n[sinks.vrchat]\nport = 70000\n")
    r = run("validate")
    assert r.returncode == 2 and "sinks.vrchat.port: 70000 is not a port" in r.stderr
    r = run("init", "--force")
    assert r.returncode == 0
    r = subprocess.run([sys.executable, "-m", "bridge", "config", "show"], capture_output=True,
                       text=True, timeout=60,
                       env={**__import__("os").environ, "SLIPPER_BRIDGE_SINKS_VRCHAT_PORT": "9444"})
    assert "port = 9444" in r.stdout and "version = 4" in r.stdout


@pytest.mark.parametrize(("env", "words"), [
    ({"SLIPPER_BRIDGE_VRCHAT_PORT": "9002"},
     "SLIPPER_BRIDGE_VRCHAT_PORT: renamed in configuration version 2; use "
     "SLIPPER_BRIDGE_SINKS_VRCHAT_PORT"),
    ({"SLIPPER_BRIDGE_ESTIMATOR_HEIGHT_M": "1.8"},
     "SLIPPER_BRIDGE_ESTIMATOR_HEIGHT_M: moved to [body] in configuration version 3; use "
     "SLIPPER_BRIDGE_BODY_HEIGHT_M"),
    ({"SLIPPER_BRIDGE_SINKS_VRCHAT_PROT": "9002"},
     "SLIPPER_BRIDGE_SINKS_VRCHAT_PROT: no such configuration key (did you mean "
     "SLIPPER_BRIDGE_SINKS_VRCHAT_PORT?)"),
    ({"SLIPPER_BRIDGE_SINKS_VRCHAT_PORT": "70000"},
     "SLIPPER_BRIDGE_SINKS_VRCHAT_PORT: 70000 is not a port (1-65535, or 0 for the default)"),
    ({"SLIPPER_BRIDGE_POSES_VRCHAT": "maybe"},
     "SLIPPER_BRIDGE_POSES_VRCHAT: 'maybe' is not a valid poses.vrchat"),
    ({"SLIPPER_BRIDGE_SINKS_VMT_INDICES": "[0, 0, 1]"},
     "SLIPPER_BRIDGE_SINKS_VMT_INDICES: [0, 0, 1]: three different VMT indices"),
])
def test_environment_mistakes_name_the_variable(env, words):
    from bridge.config import resolve

    with pytest.raises(ConfigError) as e:
        resolve(None, environ=env)
    assert str(e.value) == words or str(e.value).startswith(words), str(e.value)


def test_environment_names_that_are_not_keys_are_left_alone():
    from bridge.config import resolve

    env = {"SLIPPER_BRIDGE_CONFIG_DIR": "/x", "SLIPPER_BRIDGE_LOG_DIR": "/y",
           "SLIPPER_BRIDGE_GAITPDB": "/z", "OTHER_VRCHAT_PORT": "1"}
    assert resolve(None, environ=env) == resolve(None, environ={})


def test_migration_edge_cases(tmp_path):
    # a hand-written file in the new layout without a version line is read as it is meant
    assert load_config(write(tmp_path, "[sinks.vrchat]\nport = 9030\n")).vrchat.port == 9030
    # an old file with only endpoints
    old = load_config(write(tmp_path, '[[endpoint]]\nport = 9020\n[[endpoint.value]]\n'
                                      'address = "/a"\nsource = "waist.y"\n'))
    assert old.endpoints[0].port == 9020 and old.endpoints[0].values[0].address == "/a"
    # a Windows path in double quotes gets a hint, not only the parser's complaint
    with pytest.raises(ConfigError, match="single quotes"):
        load_config(write(tmp_path, '[source]\ncalibration = "C:\\Users\\me\\cal.json"\n'
                          .replace("\\\\", "\\")))


def test_config_upgrade_keeps_every_backup(isolated_config):
    path = isolated_config / "config.toml"
    for n in range(2):
        path.write_text(V1_FILE.replace("9010", f"90{n}0"))
        r = _config_upgrade()
        assert r.returncode == 0, r.stderr
    assert "9000" in (isolated_config / "config.toml.v1.bak").read_text()
    assert "9010" in (isolated_config / "config.toml.v1.bak.1").read_text()


def test_save_edits_an_ordinary_file_in_place(tmp_path):
    """Issues 18/19: the dashboard's Save once refused a file with a dotted key or a multi-line
    array; with tomlkit it edits them in place and keeps every comment and the order."""
    from bridge.config import load_config, save_values

    p = tmp_path / "config.toml"
    p.write_text('version = 2   # the format\n'
                 '# my own settings, in my own order\n'
                 '[sinks]\n'
                 'vrchat.port = 9005   # VRChat runs with --osc=9005:127.0.0.1:9001\n'
                 'vrchat.tracker_ids = [\n'
                 '  4,   # hip\n'
                 '  5,\n'
                 '  6,\n'
                 ']\n'
                 '\n'
                 '[estimator]\n'
                 'height_m = 1.70   # me\n')
    save_values(p, {"vrchat": {"port": 9010, "tracker_ids": [7, 5, 6]},
                    "body": {"height_m": 1.82}, "oscquery": {"address": "192.168.1.20"}})
    text = p.read_text()
    cfg = load_config(p)
    assert cfg.vrchat.port == 9010 and cfg.vrchat.tracker_ids == [7, 5, 6]
    assert cfg.body.height_m == 1.82 and cfg.oscquery.address == "192.168.1.20"
    # a version 2 file is brought to version 3 as it is edited: height_m went to [body], its
    # comment with it
    assert "version = 4   # the format" in text and "[body]" in text
    for kept in ("# the format", "# my own settings, in my own order",
                 "vrchat.port = 9010   # VRChat runs with --osc", "height_m = 1.82   # me"):
        assert kept in text, text
    assert text.index("[sinks]") < text.index("[estimator]")     # the order stays
    assert "vrchat.port = 9005   #" in (tmp_path / "config.toml.bak").read_text()   # as it was


def test_a_key_or_section_with_a_newline_in_its_name_is_still_one_line(tmp_path):
    """A TOML key may hold any character: the error quotes it with its escapes (found by
    tests/test_fuzz_parsers.py: ``[source]`` with the key "\\n" gave a two-line error)."""
    from bridge.config.load import load_config
    from bridge.core.errors import ConfigError

    p = tmp_path / "config.toml"
    for text, shown in (('[source]\n"a\\nb" = 0\n', "source.'a\\nb': unknown key"),
                        ('["x\\ny"]\nk = 1\n', "['x\\ny']: unknown section"),
                        ('[sinks."v\\nm"]\n', "sinks.'v\\nm': unknown sink")):
        p.write_text(text, encoding="utf-8")
        with pytest.raises(ConfigError) as e:
            load_config(p)
        assert "\n" not in str(e.value) and shown in str(e.value)
