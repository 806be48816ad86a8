"""Issue 20: the bridge speaks Japanese as well as English. The catalogues are complete and
compiled, the language follows the system or the config, the command line's help, errors and a
calibration on sim:// come out in Japanese under a Japanese locale, long Japanese lines are
wrapped by display width, and an English user sees English."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from rich.cells import cell_len

from bridge.core import i18n

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import i18n as catalogues  # noqa: E402  (tools/i18n.py: Babel's side)

sys.path.pop(0)


def _cli(args: list[str], lang: str, tmp_path: Path, **env: str) -> subprocess.CompletedProcess:
    e = {k: v for k, v in os.environ.items()
         if k not in ("LANGUAGE", "LC_ALL", "LC_MESSAGES", "LANG")
         and not k.startswith("SLIPPER_BRIDGE_")}
    e.update(LANG=lang, COLUMNS="80", SLIPPER_BRIDGE_CONFIG_DIR=str(tmp_path / "cfg"),
             SLIPPER_BRIDGE_LOG_DIR=str(tmp_path / "log"), PYTHONPATH=str(ROOT), **env)
    return subprocess.run([sys.executable, "-m", "bridge", *args], capture_output=True,
                          text=True, env=e, timeout=120, cwd=tmp_path)


# -- the catalogues ---------------------------------------------------------------------------
def test_every_catalogue_is_complete_and_compiled():
    # every message the code marks is translated, none fuzzy, none stale, placeholders as in
    # English, and the .mo is the compiled .po (python3 tools/i18n.py check)
    assert catalogues.problems() == []


def test_the_check_catches_a_missing_translation_and_a_changed_placeholder(tmp_path,
                                                                           monkeypatch):
    po = catalogues.po_path("ja")
    cat = catalogues.read(po, "ja")
    first = next(m for m in cat if m.id and isinstance(m.id, str) and "{" in m.id)
    first.string = first.string.replace("{", "{x").replace("}", "x}", 1)
    second = next(m for m in cat if m.id and m is not first and isinstance(m.id, str))
    second.string = ""
    copy = tmp_path / "ja" / "LC_MESSAGES" / po.name
    catalogues._write_po(cat, copy)
    monkeypatch.setattr(catalogues, "LOCALE", tmp_path)
    found = "\n".join(catalogues.problems())
    assert "placeholders" in found and "has no translation" in found and "not the compiled" in found


def test_plural_forms_follow_the_catalogue():
    i18n.set_language("ja")
    try:
        one = i18n.ngettext("expected %s argument", "expected %s arguments", 1)
        many = i18n.ngettext("expected %s argument", "expected %s arguments", 3)
        assert one == many == "引数が %s 個必要です"     # Japanese has one form
    finally:
        i18n.set_language("en")
    assert i18n.ngettext("expected %s argument", "expected %s arguments", 3).endswith("arguments")


# -- choosing the language ----------------------------------------------------------------------
@pytest.mark.parametrize(("env", "want"), [
    ({"LANG": "ja_JP.UTF-8"}, ["ja"]),
    ({"LANG": "en_GB.UTF-8", "LC_ALL": "ja_JP.eucJP"}, ["ja"]),   # LC_ALL before LANG
    ({"LANGUAGE": "fr:ja", "LANG": "de_DE"}, ["fr", "ja", "de"]),
    ({"LANG": "C.UTF-8"}, []),
    ({}, []),
])
def test_the_system_language_is_read_as_gettext_reads_it(env, want):
    assert i18n.system_languages(env, platform="linux") == want


def test_the_choice_falls_back_to_english_and_the_config_overrides_it():
    assert i18n.choose("auto", ["fr", "ja"]) == "ja"
    assert i18n.choose("auto", ["fr", "de"]) == "en"
    assert i18n.choose("en", ["ja"]) == "en"
    with pytest.raises(ValueError, match="choose one of auto, en, ja"):
        i18n.choose("klingon")


def test_a_bad_language_in_the_config_is_one_line(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('version = 2\n[ui]\nlanguage = "fr"\n')
    r = _cli(["config", "validate", "--config", str(cfg)], "C.UTF-8", tmp_path)
    assert r.returncode == 2
    assert "ui.language: 'fr'; choose one of auto, en, ja" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


# -- the command line in Japanese ------------------------------------------------------------
def test_the_help_is_japanese_under_a_japanese_locale_and_english_otherwise(tmp_path):
    ja = _cli(["--help"], "ja_JP.UTF-8", tmp_path)
    assert ja.returncode == 0
    assert ja.stdout.startswith("使い方: slipper-bridge")
    assert "フルトラ" in ja.stdout and "オプション:" in ja.stdout
    assert "キャリブレーションを取る" in ja.stdout
    en = _cli(["--help"], "C.UTF-8", tmp_path)
    assert en.stdout.startswith("usage: slipper-bridge")
    assert "Full-body tracking and walking in VR" in en.stdout
    assert not any(ord(c) > 0x2e80 for c in en.stdout)


def test_the_config_and_the_environment_override_the_locale(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('version = 2\n[ui]\nlanguage = "en"\n')
    r = _cli(["run", "--config", str(cfg), "--help"], "ja_JP.UTF-8", tmp_path)
    assert r.stdout.startswith("usage: slipper-bridge run")
    r = _cli(["--help"], "ja_JP.UTF-8", tmp_path, SLIPPER_BRIDGE_UI_LANGUAGE="en")
    assert r.stdout.startswith("usage: ")
    r = _cli(["--help"], "C.UTF-8", tmp_path, SLIPPER_BRIDGE_UI_LANGUAGE="ja")
    assert r.stdout.startswith("使い方: ")


def test_japanese_help_lines_fit_the_terminal(tmp_path):
    r = _cli(["calibrate", "--help"], "ja_JP.UTF-8", tmp_path)
    lines = r.stdout.splitlines()
    assert any("足踏み" in line for line in lines)
    for line in lines[2:]:        # the usage line is argparse's, all ASCII but its prefix
        if "/" in line and not line.strip().startswith(("--", "-")):
            continue                # a file path is one word, kept whole
        assert cell_len(line) <= 80, line


def test_a_mistake_on_the_command_line_is_one_japanese_line(tmp_path):
    r = _cli(["run", "--seconds", "0"], "ja_JP.UTF-8", tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip() == ("slipper-bridge run: エラー: 引数 --seconds: 0: 0 秒より長い時間を"
                                "指定してください（slipper-bridge run --help を参照）")


def test_a_calibration_on_sim_speaks_japanese(tmp_path):
    out = tmp_path / "cal.json"
    # four times real time: the words are what is checked, not the 12 s walk (24 s -> 6 s)
    r = _cli(["calibrate", "--source", "sim://stand?speed=4", "--countdown", "0.2", "--out",
              str(out)], "ja_JP.UTF-8", tmp_path)
    assert r.returncode == 0, r.stderr
    assert "[1/4] 立位: 両方のスリッパに乗り" in r.stdout
    assert "[2/4] 足踏み: 前に歩くつもりで" in r.stdout and "足踏み中... 片足" in r.stdout
    assert "[3/4] 右ひねり:" in r.stdout and "[4/4] 左ひねり:" in r.stdout
    assert "キャリブレーション完了。" in r.stdout
    assert f"キャリブレーションを {out} に書き込みました" in r.stdout
    assert out.exists()


# -- laying text out --------------------------------------------------------------------------
def test_wrapping_counts_wide_characters_twice_and_keeps_punctuation_off_a_line_start():
    text = ("両足を床につけたまま、無理のない範囲で体を右にひねり、そのまま保ってください。"
            "sim://stand?units=counts を使います。")
    for width in (10, 17, 24, 40):
        lines = i18n.wrap_cells(text, width)
        assert "".join(lines).replace(" ", "") == text.replace(" ", "")
        for line in lines:
            assert cell_len(line) <= width + 2 or "sim://" in line     # one word kept whole
            assert line[0] not in "、。）"
    assert i18n.wrap_cells("a plain English line", 8) == ["a plain", "English", "line"]


# -- installed with the package ---------------------------------------------------------------
def test_the_compiled_catalogue_is_in_the_wheel(tmp_path):
    # pip install . needs no extra step: the .mo goes into the package
    # (built as pip builds it: in isolation, with the build system pyproject.toml names)
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                        str(tmp_path / "wheel"), str(ROOT)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    wheel = next((tmp_path / "wheel").glob("slipper_bridge-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "bridge/locale/ja/LC_MESSAGES/slipper_bridge.mo" in names
    assert "bridge/locale/ja/LC_MESSAGES/slipper_bridge.po" in names


def test_a_run_warns_and_sums_up_in_japanese(tmp_path):
    # a warning goes to stderr, the summary at the end to stdout, both in Japanese
    from tests.helpers import free_udp_port

    listen = free_udp_port()
    r = _cli(["run", "--source", "sim://stand?first_run=0", "--seconds", "1", "--no-oscquery",
              "--no-openvr", "--vrchat", f"127.0.0.1:{free_udp_port()}", "--vrchat-listen",
              f"0.0.0.0:{listen}"], "ja_JP.UTF-8", tmp_path,
             SLIPPER_BRIDGE_DASHBOARD_ENABLED="false")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("1.") and "秒後に停止しました" in r.stdout
    assert "VRChat は OSCQuery で見つけたアプリにだけ送ります" in r.stdout   # a pose source's
    assert "| 受信 " in r.stdout and "基準取得: 静かに立ってください" in r.stdout
    warnings = [ln for ln in r.stderr.splitlines() if ln.startswith("警告: ")]
    # the open port, no walk calibration (a baseline has none), and no estimate in 1 s
    assert len(warnings) == 3, r.stderr
    assert (f"OSC の受信ポートは すべてのネットワークインターフェース（0.0.0.0:{listen}）"
            in warnings[0])
    assert warnings[1].startswith("警告: 歩行のキャリブレーションがありません")
    assert warnings[2].startswith("警告: 推定は行われませんでした")
    assert not any(ln.startswith("warning:") for ln in r.stderr.splitlines())


def test_no_module_shadows_the_translation_function():
    # ``_`` is also Python's throwaway name: a module that imports the translation function
    # and assigns ``_`` anywhere would break its messages (UnboundLocalError in a function,
    # a wrong callee at module level), and only on that code path
    import ast

    bad = []
    for path in sorted((ROOT / "bridge").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        imports = any(isinstance(n, ast.ImportFrom) and n.module == "bridge.core.i18n"
                      and any(a.name == "_" for a in n.names) for n in ast.walk(tree))
        if not imports:
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Name) and node.id == "_" and isinstance(node.ctx, ast.Store):
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno}")
            elif isinstance(node, ast.arg) and node.arg == "_":
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno} (an argument)")
    assert not bad, "assigns _ where it is the translation function: " + ", ".join(bad)


def test_every_message_is_where_babel_finds_it():
    # Babel does not look inside f-strings: a _("...") there would never be translated
    import ast

    hidden = []
    for path in sorted((ROOT / "bridge").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.JoinedStr):
                for part in ast.walk(node):
                    if (isinstance(part, ast.Call) and isinstance(part.func, ast.Name)
                            and part.func.id in ("_", "ngettext")
                            and any(isinstance(a, ast.Constant) for a in part.args)):
                        hidden.append(f"{path.relative_to(ROOT)}:{part.lineno}")
    assert not hidden, "a message inside an f-string: " + ", ".join(hidden)


def test_an_output_with_nobody_listening_says_so_in_japanese(tmp_path):
    from tests.helpers import closed_udp_port

    port = closed_udp_port()
    r = _cli(["run", "--source", "sim://stand", "--seconds", "3", "--no-oscquery",
              "--no-openvr", "--vrchat", f"127.0.0.1:{port}"], "ja_JP.UTF-8", tmp_path,
             SLIPPER_BRIDGE_DASHBOARD_ENABLED="false")
    assert r.returncode == 0, r.stderr
    assert (f"127.0.0.1:{port} で誰も待ち受けていません（VRChat は OSC をオンにして動いて"
            "いますか？）") in r.stdout


def test_a_mistake_in_the_config_file_is_one_japanese_line(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('version = 2\n[sinks.vrchat]\nport = 70000\n')
    r = _cli(["config", "validate", "--config", str(cfg)], "ja_JP.UTF-8", tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip() == (f"slipper-bridge: エラー: {cfg}: sinks.vrchat.port: 70000 は"
                                "ポート番号ではありません（1～65535、または既定の 0）")


def test_a_dead_cell_in_a_calibration_is_named_in_japanese():
    from bridge.core.calibration import Calibration
    from bridge.core.errors import CalibrationError

    def problem() -> str:
        with pytest.raises(CalibrationError) as e:
            Calibration(standing_kg=(8.9, 8.6, 0.1, 8.9, 8.7, 8.8, 8.6, 8.9),
                        twist_right_kg=(7.0, 7.0), twist_left_kg=(-7.0, -7.0))
        return str(e.value)

    english = problem()
    i18n.set_language("ja")
    try:
        japanese = problem()
    finally:
        i18n.set_language("en")
    assert english == ("standing_kg[2]: right heel-left reads 0.10 kg while the mean cell reads "
                       "7.7 kg; the cell looks dead or unplugged")
    assert japanese == ("standing_kg[2]: セルの平均が 7.7 kg なのに 右足 かかとの左 は 0.10 kg "
                        "です。セルが壊れているか、抜けているようです")


def test_a_broken_calibration_file_is_one_japanese_line(tmp_path):
    # The user's file, edited by hand or cut short: what run and replay report on it.
    from bridge.core.calibration import Calibration, save_calibration

    save_calibration(Calibration.from_standing([8.8] * 8), tmp_path / "c.json")
    d = json.loads((tmp_path / "c.json").read_text())
    d["standing_kg"] = d["standing_kg"][:7]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(d))
    cut = tmp_path / "cut.json"
    cut.write_text((tmp_path / "c.json").read_text()[:40])
    for path, english, japanese in (
            (bad, "standing_kg: has 7 values, expected 8",
             "standing_kg: 値が 7 個あります。8 個のはずです"),
            (cut, "not valid JSON (line", "正しい JSON ではありません（")):
        for lang, want in (("C.UTF-8", english), ("ja_JP.UTF-8", japanese)):
            r = _cli(["run", "--source", "sim://stand", "--seconds", "1", "--calibration",
                      str(path), "--no-oscquery", "--no-openvr"], lang, tmp_path)
            assert r.returncode == 2, r.stderr
            assert len(r.stderr.strip().splitlines()) == 1 and want in r.stderr, r.stderr


def test_a_replay_sums_up_in_japanese(tmp_path):
    rec = tmp_path / "walk.csv"
    r = _cli(["record", "--source", "sim://walk_forward?seconds=3&paced=0", "--no-vrchat",
              "--no-oscquery", str(rec)], "ja_JP.UTF-8", tmp_path)
    assert r.returncode == 0, r.stderr
    # without the live run's calibration beside it: the standing baseline of its first 2 s
    (tmp_path / "walk.csv.meta.json").unlink()
    out = tmp_path / "out.csv"
    r = _cli(["replay", str(rec), "--out", str(out)], "ja_JP.UTF-8", tmp_path)
    assert r.returncode == 0, r.stderr
    rows = len(rec.read_text().splitlines()) - 1
    assert r.stdout.startswith(f"{out}: {rows} 行（"), r.stdout
    assert "→ 移動 " in r.stdout and "キャリブレーション: 最初の 2 秒の立位の基準" in r.stdout


@pytest.mark.parametrize(("source", "english", "japanese"), [
    ("sim://nosuch", "sim://nosuch: unknown scenario; choose one of",
     "sim://nosuch: 不明なシナリオです。"),
    ("sim://tour?rate_hz=fast", "rate_hz='fast' is not a number",
     "rate_hz='fast' は数値ではありません"),
    ("/dev/no-such-slippers", "cannot open the serial port /dev/no-such-slippers:",
     "シリアルポート /dev/no-such-slippers を開けません:"),
])
def test_a_wrong_source_is_one_line_in_either_language(tmp_path, source, english, japanese):
    # the first-hour mistakes: a typo in the scenario, an option, the port
    for lang, want in (("C.UTF-8", english), ("ja_JP.UTF-8", japanese)):
        r = _cli(["run", "--source", source, "--seconds", "1", "--no-oscquery", "--no-openvr"],
                 lang, tmp_path)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert want in r.stderr, r.stderr


def test_config_init_comments_the_file_in_japanese_and_it_loads(tmp_path):
    from dataclasses import replace

    from bridge.config import defaults, load_config

    path = tmp_path / "config.toml"
    r = _cli(["config", "init", "--config", str(path)], "ja_JP.UTF-8", tmp_path)
    assert r.returncode == 0, r.stderr
    text = path.read_text(encoding="utf-8")
    assert text.startswith("# slipper-bridge の設定（docs/configuration.md）\n")
    assert 'height_m = 1.7    # 立ったときの身長' in text
    # the comments are only comments
    assert replace(load_config(path), path="") == defaults()


def test_the_steamvr_poses_state_is_japanese():
    # what the status line and the dashboard show for the headset's poses
    from bridge.sources.openvr_poses import OpenVRPoses

    i18n.set_language("ja")
    try:
        missing = OpenVRPoses(openvr=None).status()
    finally:
        i18n.set_language("en")
    # before the first poll: the package is missing, or the connection is still to come
    assert missing in ("openvr パッケージが入っていません: pip install 'slipper-bridge[openvr]'",
                       "SteamVR に接続しています"), missing
    assert OpenVRPoses(openvr=None).status() in (
        "the openvr package is not installed: pip install 'slipper-bridge[openvr]'",
        "connecting to SteamVR")


def test_a_taken_port_is_named_in_japanese(tmp_path):
    # the first hour's likeliest clash: another OSC app on VRChat's output port
    import socket

    from tests.helpers import closed_udp_port

    port = closed_udp_port()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as held:
        held.bind(("127.0.0.1", port))
        r = _cli(["run", "--source", "sim://stand?first_run=0", "--seconds", "1", "--no-oscquery",
                  "--no-openvr", "--vrchat-listen", str(port)], "ja_JP.UTF-8", tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert f"127.0.0.1:{port} (UDP, VRChat の姿勢出力) で OSC を待ち受けできません: " in r.stderr
    assert "が使っています" in r.stderr        # who holds it, as Linux can tell


def test_speaking_another_language_is_one_threads_own():
    # the dashboard builds a Japanese page's snapshot in the tick thread while the tray and
    # the status line go on in the user's English
    import threading

    inside, outside = threading.Event(), threading.Event()
    seen: dict[str, str] = {}

    def page() -> None:
        with i18n.speaking("ja"):
            seen["page"] = i18n._("running")
            inside.set()
            outside.wait(5)
        seen["page after"] = i18n._("running")

    t = threading.Thread(target=page)
    t.start()
    assert inside.wait(5)
    seen["other thread"] = i18n._("running")
    outside.set()
    t.join(5)
    assert seen == {"page": "動作中", "other thread": "running", "page after": "running"}
