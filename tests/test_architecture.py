"""The layers of docs/architecture.md hold: no module imports a layer above its own.

Every import counts, at the top of a module, inside a function or under ``TYPE_CHECKING``: an
import hidden in a function to dodge a cycle is still an arrow pointing up.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "bridge"

# Bottom to top. A module may import its own layer and the ones below it.
LAYERS = ("core", "protocols", "net", "estimator", "calibration", "sources", "sinks", "config",
          "runtime", "offline", "devtools", "ui")
# modules directly in bridge/: the package's version is at the bottom, ``python -m bridge`` at
# the top
ROOT_MODULES = {"bridge": "core", "bridge.__main__": "ui"}


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def layer_of(module: str) -> str:
    if module in ROOT_MODULES:
        return ROOT_MODULES[module]
    parts = module.split(".")
    if len(parts) >= 2 and parts[1] in LAYERS:
        return parts[1]
    raise AssertionError(f"{module} is in no layer: put it in one of bridge/{{{','.join(LAYERS)}}}/"
                         " or name it in ROOT_MODULES")


def bridge_imports(path: Path) -> list[tuple[int, str]]:
    """(line, imported module) for every import of a bridge module in ``path``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "bridge"]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.split(".")[0] == "bridge":
                out.append((node.lineno, node.module))
        elif isinstance(node, ast.ImportFrom):
            raise AssertionError(f"{path}:{node.lineno}: a relative import; name the module")
    return out


def test_every_module_is_in_a_layer():
    for path in sorted(PACKAGE.rglob("*.py")):
        layer_of(_module_name(path))


def test_no_module_imports_a_layer_above_its_own():
    rank = {name: k for k, name in enumerate(LAYERS)}
    upward = []
    for path in sorted(PACKAGE.rglob("*.py")):
        mine = layer_of(_module_name(path))
        for line, imported in bridge_imports(path):
            theirs = layer_of(imported)
            if rank[theirs] > rank[mine]:
                upward.append(f"{path.relative_to(ROOT)}:{line} ({mine}) imports {imported} "
                              f"({theirs})")
    assert not upward, "imports that point up a layer:\n  " + "\n  ".join(upward)


MAX_MODULE_LINES = 450     # issue 33: a module past this has more than one job


def test_no_module_is_longer_than_one_job_allows():
    long = {str(p.relative_to(ROOT)): n for p in sorted(PACKAGE.rglob("*.py"))
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES}
    assert not long, f"modules over {MAX_MODULE_LINES} lines: {long}"


def test_the_check_sees_an_import_that_points_up(tmp_path):
    # the check itself: an estimator module importing the runtime, inside a function
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from bridge.runtime.service import Service\n    return Service\n",
                   encoding="utf-8")
    (line, imported), = bridge_imports(bad)
    assert (line, imported) == (2, "bridge.runtime.service")
    assert LAYERS.index(layer_of(imported)) > LAYERS.index(layer_of("bridge.estimator.paper"))


# -- the worked examples of docs/architecture.md, "Adding things" --------------------------------

RAMP_MODULE = '''"""A source of its own: the user stands on both slippers, ``seconds`` long."""

from bridge.core.frames import LoadFrame
from bridge.sources.base import UNIT_KG, IteratorSource, SourceInfo


def open_ramp(url, **kw):
    seconds = url.take_float("seconds", 4.0, 0.1, 60.0)
    kg = url.take_float("kg", 8.75, 1.0, 50.0)
    url.reject_unused()
    frames = (LoadFrame(i / 100.0, (kg,) * 8, seq=i) for i in range(round(seconds * 100)))
    return IteratorSource(url.text, frames, paced=False)


# what it is, before it is opened: loads in kg, and not the user's slippers
open_ramp.describe = lambda url: SourceInfo(device=False, unit=UNIT_KG)
'''


def _install(site: Path, name: str, entry_points: str) -> None:
    """A package installed as pip installs one, as far as entry points go: its dist-info, with
    METADATA and entry_points.txt, on a folder of sys.path."""
    dist = site / f"{name}-1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 1.0\n",
                                   encoding="utf-8")
    (dist / "entry_points.txt").write_text(entry_points, encoding="utf-8")


def test_adding_a_source_is_its_module_and_one_entry_point(tmp_path, monkeypatch):
    from bridge import sources
    from bridge.runtime.service import Service

    (tmp_path / "ramp_source.py").write_text(RAMP_MODULE, encoding="utf-8")   # 1. its module
    _install(tmp_path, "ramp_source", "[slipper_bridge.sources]\nramp = ramp_source:open_ramp\n")
    monkeypatch.syspath_prepend(str(tmp_path))                                # 2. installed
    assert "ramp" in sources.schemes()
    info = sources.describe_source("ramp://?seconds=4")         # asked of it, not guessed
    assert not info.device and not info.needs_tare
    src = sources.open_source("ramp://?seconds=4")
    svc = Service(src, [])
    while svc.tick():
        pass
    assert src.frames_read == 400 and svc.ready          # the baseline was taken from it
    rig = svc.stats.last_rig
    assert rig is not None and rig.contact_r and rig.contact_l
    # and its options are checked like every source's
    from bridge.core.errors import ConfigError

    with pytest.raises(ConfigError, match="nope"):
        sources.open_source("ramp://?nope=1")


def test_an_installed_source_that_fails_to_load_is_one_line(tmp_path, monkeypatch):
    from bridge import sources
    from bridge.core.errors import ConfigError

    _install(tmp_path, "broken_source", "[slipper_bridge.sources]\nbroken = no_such_module:x\n"
                                        "sim = no_such_module:y\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ConfigError, match=r"broken:// is installed by a package that fails to "
                                          r"load \(no_such_module:x: No module named"):
        sources.open_source("broken://")
    # a built-in scheme is never taken over
    assert sources.open_source("sim://stand?seconds=1").url.startswith("sim://")


def test_adding_an_estimator_mode_is_a_subclass_and_one_entry(monkeypatch):
    from bridge import estimator
    from bridge.estimator.paper import PaperEstimator
    from tests.helpers import sim_frames

    class NeverTurns(PaperEstimator):          # 1. a subclass, overriding one of the hooks
        mode = "never-turns"

        def _turn(self, cells_r, cells_l, total_r, total_l, phase, t_s):
            return 0.0

    monkeypatch.setitem(estimator.ESTIMATORS, "never-turns", NeverTurns)    # 2. the entry
    from bridge.offline.replay import estimate_rows

    rows = [(f.t_s, f.values) for f in sim_frames("turn_left", 6.0)]
    paper = list(estimate_rows(rows, mode="paper"))
    mine = list(estimate_rows(rows, mode="never-turns"))
    assert abs(paper[-1].heading_deg) > 20.0           # the paper's mode turns with the user ...
    assert mine[-1].heading_deg == 0.0                 # ... the new mode, by its hook, does not
    assert max(r.waist.position[1] for r in mine) > 0.5   # and estimates everything else


def test_adding_a_sink_is_its_module(tmp_path, monkeypatch, caplog):
    """tests/example_sink.py is a new output: one module (the sink, its [sinks.example] keys,
    its factory and its KIND), installed as a package is, with one entry point. The config then
    reads, checks and writes its keys, the session builds it from the file, and the service
    feeds it; the shared sink suite runs it too (tests/test_sink_suite.py::TestExampleSink)."""
    from bridge.config import load_config, resolve, to_toml
    from bridge.core.errors import ConfigError
    from bridge.runtime.app import build_session
    from bridge.sinks import registry
    from tests.helpers import sim_frame_count
    from tests.osc_capture import OscCapture

    # it could live in bridge/sinks/: it imports nothing above the sinks' layer
    path = ROOT / "tests" / "example_sink.py"
    above = [m for _line, m in bridge_imports(path)
             if LAYERS.index(layer_of(m)) > LAYERS.index("sinks")]
    assert not above, above
    _install(tmp_path, "example_sink", "[slipper_bridge.sinks]\n"
                                       "example = tests.example_sink:KIND\n"
                                       "vrchat = tests.example_sink:KIND\n"     # a built-in's
                                       "broken = no_such_module:KIND\n"
                                       "notakind = tests.example_sink:build\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_KINDS", {})         # read the installed packages afresh
    with caplog.at_level("WARNING", logger="bridge.sinks.registry"):
        kinds = registry.sink_kinds()
    assert list(kinds) == [*registry.BUILTIN, "example"]
    assert kinds["vrchat"].doc == "docs/vrchat.md"      # the built-in stays
    skipped = [r.getMessage() for r in caplog.records]
    assert len(skipped) == 3, skipped
    assert any("vrchat = 'tests.example_sink:KIND'" in m and "taken" in m for m in skipped)
    assert any("no_such_module" in m and "failed to load" in m for m in skipped)
    assert any("is not a SinkKind" in m for m in skipped)
    with OscCapture() as cap:
        path = tmp_path / "config.toml"
        path.write_text(
            'version = 3\n[source]\nurl = "sim://walk_forward?seconds=4&speed=4"\n'
            '[sinks.vrchat]\nenabled = false\n[oscquery]\nenabled = false\n'
            '[poses]\nvrchat = false\nopenvr = "off"\n'
            f'[sinks.example]\nenabled = true\nport = {cap.port}\n', encoding="utf-8")
        cfg = resolve(path, environ={})
        session = build_session(cfg)
        assert f"example -> 127.0.0.1:{cap.port}" in session.notes
        session.run()
        cap.settle()
    hips = cap.values("/example/hip")
    frames = session.service.stats.frames
    assert frames == sim_frame_count("walk_forward", 4)
    # one bundle per estimated tick (paced at 4x, so none is lost on loopback); the simulated
    # user calibrated first, so every tick is estimated (no baseline to wait for)
    assert frames >= len(hips) >= 0.95 * frames
    assert sorted(h[1] for h in hips)[len(hips) // 2] == pytest.approx(0.90, abs=0.05)
    # its keys are the config's like any other's: checked in the file and the environment,
    # written by config show, the four every output has first
    bad = tmp_path / "bad.toml"
    bad.write_text("version = 3\n[sinks.example]\nport = 70000\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"sinks\.example\.port"):
        load_config(bad)
    env = resolve(path, environ={"SLIPPER_BRIDGE_SINKS_EXAMPLE_PORT": "9123"})
    assert env.section("example").port == 9123
    shown = to_toml(cfg)
    keys = [line.split(" = ")[0] for line in shown.split("[sinks.example]\n")[1].splitlines()]
    assert keys[:4] == ["enabled", "host", "port", "rate_hz"]


# What the ui and health may ask of the running service: its controls, and the status snapshot
# (runtime/status.py) for everything they show.
SERVICE_SURFACE = {"status", "observers", "stop", "recenter", "toggle_pause", "calibrate",
                   "check_calibration",
                   "retry_calibration", "cancel_calibration", "retune", "call_soon",
                   "choose_vrchat"}


def _service_attributes(path: Path) -> list[tuple[int, str]]:
    """(line, attribute) for every ``service.X`` / ``self.service.X`` / ``session.service.X``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if not isinstance(node, ast.Attribute):
            continue
        base = node.value
        named = (isinstance(base, ast.Name) and base.id == "service") or (
            isinstance(base, ast.Attribute) and base.attr == "service")
        if named:
            out.append((node.lineno, node.attr))
    return out


def test_the_ui_and_health_read_the_service_only_through_its_status():
    """The terminal line, the tray, the dashboard and health show what the tick's frozen
    snapshot says (Service.status()), and act through the service's controls; none reaches
    into its stats, sinks, source or pipeline."""
    files = [*sorted((PACKAGE / "ui").rglob("*.py")), PACKAGE / "runtime" / "health.py"]
    found = {(f.relative_to(ROOT).as_posix(), line, attr) for f in files
             for line, attr in _service_attributes(f)}
    assert {attr for _f, _l, attr in found} >= {"status", "observers"}   # the check sees them
    inside = sorted((f, line, attr) for f, line, attr in found if attr not in SERVICE_SURFACE)
    assert not inside, "reaches into the service: " + ", ".join(
        f"{f}:{line} service.{attr}" for f, line, attr in inside)


def test_one_status_snapshot_per_tick_shared_by_its_readers():
    import dataclasses

    from bridge.runtime.service import Service
    from bridge.sources.sim import SimSource
    from tests.helpers import baseline_ticks, sim_frame_count

    svc = Service(SimSource("walk_forward", seconds=1.0, paced=False))
    seen: list[list] = [[], []]
    svc.observers.append(lambda status: seen[0].append(status()))
    svc.observers.append(lambda status: seen[1].append(status()))
    while svc.tick():
        pass
    a, b = seen
    frames = sim_frame_count("walk_forward", 1.0)
    # one call per tick and observer: a tick per frame, and the last finds the source ended
    assert len(a) == len(b) == frames + 1
    assert all(x is y for x, y in zip(a, b, strict=True))       # one object per tick ...
    assert len({id(x) for x in a}) == len(a)                     # ... a new one each tick
    assert not a[baseline_ticks() - 1].ready and a[baseline_ticks()].ready
    assert a[-1].rig is not None and a[-1].frames == frames and a[-1].finished
    with pytest.raises(dataclasses.FrozenInstanceError):
        a[-1].frames = 0   # type: ignore[misc]


class _Out:
    """An output that counts its writes (its state is the base's: "N out", translated)."""

    @staticmethod
    def make():
        from bridge.sinks.base import Sink

        class Out(Sink):
            name = "out"

            def _write(self, tick) -> None:
                pass

        return Out()


def test_the_observers_see_the_finished_tick_even_after_a_sink_looked_mid_tick():
    """The terminal's status line is a sink, first in the list: what it reads is taken before
    the outputs after it wrote. The tray and the dashboard, observers at the tick's end, get
    a snapshot of the finished tick, with this tick's writes counted."""
    from bridge.runtime.service import Service
    from bridge.sinks.base import Sink
    from bridge.sources.sim import SimSource

    class Peek(Sink):          # reads the status during the tick, as the status line does
        name = "peek"
        is_output = False

        def _write(self, tick) -> None:
            self.mid = svc.status()

    peek, out = Peek(), _Out.make()
    svc = Service(SimSource("stand", seconds=0.5, paced=False), [peek, out])
    ends: list = []
    svc.observers.append(lambda status: ends.append(status()))
    for _ in range(5):
        svc.tick()
    assert peek.mid.outputs[0].state.startswith(f"{out.written - 1} ")   # before out wrote
    assert ends[-1].outputs[0].state.startswith(f"{out.written} ")       # after it did
    assert ends[-1] is svc.status()                   # and that is the tick's snapshot


@pytest.mark.parametrize("japanese_first", [True, False])
def test_each_reader_of_a_tick_gets_the_status_in_its_own_language(japanese_first):
    """The dashboard builds its pages' snapshots inside i18n.speaking(lang); the tray reads in
    the user's language. In one tick each gets its own words, whichever asks first."""
    from bridge.core import i18n
    from bridge.runtime.service import Service
    from bridge.sources.sim import SimSource

    assert i18n.language() == "en"
    svc = Service(SimSource("stand", seconds=0.5, paced=False), [_Out.make()])
    got: dict[str, list] = {"en": [], "ja": []}

    def english(status) -> None:
        got["en"].append(status())

    def japanese(status) -> None:
        with i18n.speaking("ja"):
            got["ja"].append(status())

    svc.observers += [japanese, english] if japanese_first else [english, japanese]
    for _ in range(3):
        svc.tick()
    assert got["en"][-1].outputs[0].state == "3 out"
    assert got["ja"][-1].outputs[0].state != "3 out" and "3" in got["ja"][-1].outputs[0].state
    assert got["en"][-1] is not got["ja"][-1]
