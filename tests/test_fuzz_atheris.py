"""A short coverage-guided fuzzing run of the device frame decoder (tests/fuzz/frame_decoder.py,
atheris). The hypothesis fuzzing of every parser is in tests/test_fuzz_parsers.py; this adds
libFuzzer's coverage feedback for the one parser that reads bytes from hardware."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import in_ci

HARNESS = Path(__file__).parent / "fuzz" / "frame_decoder.py"
REPO = Path(__file__).resolve().parents[1]


def test_the_frame_decoder_survives_coverage_guided_fuzzing(tmp_path):
    try:
        import atheris  # noqa: F401
    except ImportError:
        msg = "atheris is not installed (pip install atheris; Linux x86_64 wheels)"
        if in_ci():
            pytest.fail("CI needs " + msg)
        pytest.skip(msg)
    # a fixed seed and a bounded run: the same inputs every time, a few seconds here
    r = subprocess.run([sys.executable, str(HARNESS), "-runs=60000", "-seed=1",
                        "-max_total_time=30", "-print_final_stats=1"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120,
                       env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"})
    crashes = sorted(tmp_path.glob("crash-*"))
    assert r.returncode == 0 and not crashes, (
        f"atheris found an input the decoder fails on: {crashes}\n{r.stderr[-3000:]}")
    assert "Done" in r.stderr and "stat::number_of_executed_units" in r.stderr
