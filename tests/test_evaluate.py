"""``slipper-bridge evaluate``: the suite runs, its figures mean what they say, and the paper
mode shows on it the weaknesses issue 8 names (the baseline an improved mode must beat)."""

from __future__ import annotations

import subprocess
import sys

from bridge.offline.evaluation import SUITE, run_case


def test_evaluate_prints_one_row_per_case_and_mode(gaitpdb_dir, tmp_path):
    r = subprocess.run([sys.executable, "-m", "bridge", "evaluate", "--gaitpdb",
                        str(gaitpdb_dir), "--users", "0"], capture_output=True, text=True,
                       timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    text, legend = r.stdout.split("columns (target):")
    rows = [line for line in text.splitlines()[2:] if line.strip()]
    # issue 18: what each column means, and its target, under the table
    for column, target in (("start s", "<= 0.15 s"), ("false deg/min", "<= 5 deg/min"),
                           ("10 deg s", "<= 0.3 s"), ("contact", "at least paper's")):
        line = next(ln for ln in legend.splitlines() if ln.strip().startswith(column))
        assert target in line
    assert "suite 1/" in r.stderr                          # where it is, while it runs
    records = len(list(gaitpdb_dir.glob("*_??.txt")))
    assert len(rows) == 2 * (len(SUITE) + records)       # both modes, side by side
    assert sum(line.startswith("gaitpdb ") for line in rows) == 2 * records
    assert sum(" improved " in line for line in rows) == len(SUITE) + records
    assert f"{len(SUITE) + records} cases x 2 modes" in r.stderr


def test_the_paper_baseline_on_the_suite():
    by_name = {c.name: run_case(c, "paper") for c in SUITE}
    straight = by_name["straight walk 30 s"]
    assert abs(straight.false_turn) > 100.0            # issue 8: > 100 deg/min on real walking
    assert by_name["turn right"].turn_deg > 20.0 > -20.0 > by_name["turn left"].turn_deg
    stop = by_name["start-stop forward"]
    # the first 10 cm the way the user leans come later than issue 8's 0.15 s
    assert stop.start_lag_s is not None and stop.start_lag_s > 0.15
    for r in by_name.values():
        assert r.contact_agreement > 0.9 and abs(r.step_error) <= 2


def test_a_bad_records_folder_is_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "bridge", "evaluate", "--gaitpdb",
                        str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "no gaitpdb records" in r.stderr


def test_evaluate_on_a_board_prints_each_boards_suite_and_the_board_users(tmp_path):
    """``evaluate --board`` (issue 34): the suite on a rigid, a middling and a soft board, and
    the board users of the held-out population against the slippers' targets; without real
    records (an empty --data), no real rows."""
    empty = tmp_path / "data"
    empty.mkdir()
    r = subprocess.run([sys.executable, "-m", "bridge", "evaluate", "--board", "--users", "1",
                        "--data", str(empty)], capture_output=True, text=True, timeout=300,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = r.stdout
    for warp in ("warp 0.0", "warp 0.5", "warp 1.0"):
        assert sum(warp in line for line in out.splitlines()) == len(SUITE)
    turns = [line for line in out.splitlines() if line.startswith("turn right")]
    assert len(turns) == 3 and all(float(line.split()[-4]) > 45.0 for line in turns)
    assert "worst over a population of 1 board users" in out
    assert "a twist let go, stepping on: turn 1-2 s after" in out
    assert "real walks through a board" not in out
    assert "board of warp 0.0: " in r.stderr                # where it is, while it runs
