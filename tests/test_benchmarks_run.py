"""Every benchmark starts and prints its figures, for a few ticks (issue 33, part 5).

A benchmark nobody runs rots: two of them (``bench_dashboard.py``, ``bench_tick_cold.py``)
had not started since issue 19 changed what a session builds, and nothing said so. Here each
performance benchmark runs as a user runs it, as a process, for a second or a few dozen ticks;
its figures are not checked (they are measurements, for docs/performance.md, and a loaded
machine moves them), only that it ran to the end and printed them.

The two target measurements that take minutes even for one simulated user
(``user_behaviours.py``, ``cell_faults.py``) and the research studies (``studies/``) are
started with ``--help``: every module they import is imported and their arguments parse, which
is what a change elsewhere breaks; their own runs stay in the benchmarks (docs/performance.md
gives the commands).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# benchmark -> the arguments of a short run
SHORT_RUNS: dict[str, list[str]] = {
    "bench_budget.py": ["--seconds", "1"],
    "bench_dashboard.py": ["--seconds", "1"],
    "bench_estimator.py": ["--seconds", "1", "--repeats", "1"],
    "bench_serial.py": ["--seconds", "1"],
    "bench_soak.py": ["--hours", "0.0005"],
    "bench_tick_cold.py": ["--ticks", "20"],
    "bench_tick_cost.py": ["--ticks", "50"],
    "bench_tick_profile.py": ["--ticks", "50", "--top", "5"],
    "bench_vrchat.py": ["--ticks", "50"],
    "bench_wake_floor.py": ["--seconds", "1"],
    "tracker_speeds.py": ["--scenarios", "walk_forward", "--mode", "input"],
}
STARTED_ONLY = ("user_behaviours.py", "cell_faults.py")
HELPERS = ("harness.py",)        # imported by the benchmarks, not one itself
# what a short run must print besides figures
SAYS = {"bench_budget.py": ("a process that reads:", "a process that decodes, encodes",
                            "the bridge over the floor:")}


def _run(script: Path, args: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(script), *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=300, check=False)


def test_every_benchmark_is_run_here():
    present = {p.name for p in (ROOT / "benchmarks").glob("*.py")}
    assert present == set(SHORT_RUNS) | set(STARTED_ONLY) | set(HELPERS), (
        "a benchmark without a short run here (or one listed that is gone)")


@pytest.mark.parametrize("name", sorted(SHORT_RUNS))
def test_a_benchmark_runs_for_a_few_ticks(name: str) -> None:
    r = _run(ROOT / "benchmarks" / name, SHORT_RUNS[name])
    assert r.returncode == 0, f"{name} failed:\n{r.stderr[-3000:]}"
    assert any(ch.isdigit() for ch in r.stdout), f"{name} printed no figures:\n{r.stdout}"
    for words in SAYS.get(name, ()):
        assert words in r.stdout, f"{name} did not say {words!r}:\n{r.stdout}"


@pytest.mark.parametrize("script", [*(f"benchmarks/{n}" for n in STARTED_ONLY),
                                    *sorted(f"studies/{p.name}"
                                            for p in (ROOT / "studies").glob("*.py"))])
def test_a_long_measurement_starts(script: str) -> None:
    r = _run(ROOT / script, ["--help"])
    assert r.returncode == 0, f"{script} does not start:\n{r.stderr[-3000:]}"
    assert "usage:" in r.stdout


def test_the_tick_is_timed_without_the_profiler_too():
    r = _run(ROOT / "benchmarks" / "bench_tick_profile.py", ["--no-profile", "--ticks", "20"])
    assert r.returncode == 0, r.stderr[-3000:]
    assert "ticks, VRChat + VMT + VMC, hot: min" in r.stdout, r.stdout
