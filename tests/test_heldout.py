"""Issue 16's held-out evaluation: the second load generator does what its docstring says a
foot does, users are reproducible and different, the held-out rows fold real records apart by
subject, and the paper mode shows on them the false turns issue 16 measured."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from bridge.offline.evaluation import folds, heldout
from bridge.offline.loadgen import Act, Disturbance, LoadGenerator, draw_user


def _loads(user, script, dist=()):
    rows = LoadGenerator(user, dist).run(script)
    return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])


def test_a_user_is_reproducible_and_users_differ():
    a, b = draw_user(4), draw_user(5)
    assert a == draw_user(4) and a != b
    _, la = _loads(a, [Act(1.0), Act(2.0, True)])
    _, la2 = _loads(a, [Act(1.0), Act(2.0, True)])
    assert np.array_equal(la, la2)
    for seed in range(1, 40):
        u = draw_user(seed)
        assert 0.5 <= u.stride_hz <= 1.5 and all(0.93 <= g <= 1.07 for g in u.gains)


def test_standing_carries_the_body_weight_and_stepping_lifts_each_foot():
    user = draw_user(3)
    t, loads = _loads(user, [Act(2.0), Act(6.0, True)])
    stand = loads[t < 2.0].sum(axis=1)
    assert abs(np.mean(stand) - user.mass_kg) < 0.08 * user.mass_kg    # gains +-7 %, drift
    right, left = loads[:, 0:4].sum(axis=1), loads[:, 4:8].sum(axis=1)
    stepping = t > 2.5
    for foot in (right, left):
        lifted = foot[stepping] < 0.1 * user.mass_kg
        assert 0.15 < np.mean(lifted) < 0.6          # each foot swings part of every stride


def test_a_heel_wobble_moves_the_heel_pair_only_and_a_twist_moves_both():
    user = draw_user(7)
    script = [Act(1.0), Act(4.0, True)]
    _, plain = _loads(user, script)
    _, wobbly = _loads(user, script, (Disturbance("heel", 0.15, 6.0, True),))
    diff = wobbly - plain
    toe_cells, heel_cells = [0, 3, 4, 7], [1, 2, 5, 6]
    assert np.allclose(diff[:, toe_cells], 0.0, atol=1e-9)     # the toe cells unchanged
    assert np.max(np.abs(diff[:, heel_cells])) > 1.0
    # heel-left against heel-right: the heel's total moves only by the cells' gains (+-7 %)
    assert np.max(np.abs(diff[:, 1] + diff[:, 2])) < 0.15 * np.max(np.abs(diff[:, 1]))
    _, twisted = _loads(user, [Act(1.0), Act(4.0, True, twist=0.08)])
    d = twisted - plain
    # a right twist: toe-right up, toe-left down, heel-left up, heel-right down, on each foot
    late = slice(200, None)
    for tr, hr, hl, tl in ((0, 1, 2, 3), (4, 5, 6, 7)):
        loaded = plain[late, tr] + plain[late, tl] > 5.0
        assert np.mean(d[late, tr][loaded] - d[late, tl][loaded]) > 0
        assert np.mean(d[late, hl][loaded] - d[late, hr][loaded]) > 0



def _cop_v(loads):
    """Each frame's forward centre of pressure of each foot, half-foot units."""
    out = []
    for cells in (loads[:, 0:4], loads[:, 4:8]):
        tr, hr, hl, tl = cells.T
        out.append((tr + tl - hr - hl) / cells.sum(axis=1))
    return out


@pytest.mark.parametrize("lean", [0.3, -0.3])
def test_a_held_lean_moves_the_centre_of_pressure_by_the_lean(lean):
    # A lean held still puts the centre of pressure under the centre of mass: standing, each
    # foot's centre of pressure moves by the lean (the cells' gains, +-7 %, blur it a little).
    for seed in (2, 6, 9):
        user = draw_user(seed)
        t, plain = _loads(user, [Act(3.0)])
        _, leaning = _loads(user, [Act(1.0), Act(2.0, lean=(0.0, lean))])
        held = t > 2.0
        for p, q in zip(_cop_v(plain), _cop_v(leaning), strict=True):
            moved = np.mean(q[held] - p[held])
            assert abs(moved - lean) < 0.15 * abs(lean), (seed, moved)
def test_the_folds_are_subject_disjoint(gaitpdb_dir):
    f = folds.records(gaitpdb_dir.parent)
    tune = {p.stem.split("_")[0] for p in f[folds.TUNE]}
    report = {p.stem.split("_")[0] for p in f[folds.REPORT]}
    assert not tune & report
    assert {p.stem for p in gaitpdb_dir.glob("*_01.txt")} <= {p.stem for p in f[folds.REPORT]}


def test_the_paper_mode_turns_by_itself_on_a_wobbling_heel_held_out():
    pop = heldout.population(["paper"], users=1)["paper"]
    assert pop["common_wobble_turn"][0] > 3.0          # issue 16: the paper's 4.4 failure
    assert pop["twist_first"][0] < 1.0                 # ... and it turns at once when twisted
    table, met = heldout.held_out_table({"paper": pop}, {}, ["paper"], 1)
    assert not met and "(target missed)" in table
    assert sum(1 for line in table.splitlines() if "population of 1" in line) == sum(
        1 for r in heldout.ROWS if not r.real)


def test_a_real_record_gives_every_real_row(gaitpdb_dir):
    r = heldout.real_record(gaitpdb_dir / "JuCo01_01.txt", "paper")
    assert set(r) == {row.key for row in heldout.ROWS if row.real}
    assert r["real_drift"] > 50.0                  # the paper's roll-over turning (86 deg/min
    # from 20 s on: the first 20 s are the record's walk calibration)
    assert 0.8 < r["real_contact"] < 1.0 and math.isfinite(r["real_touch_lag"])


def test_evaluate_prints_the_held_out_rows(gaitpdb_dir, tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    (data / "gaitpdb").symlink_to(gaitpdb_dir)
    r = subprocess.run([sys.executable, "-m", "bridge", "evaluate", "--mode", "paper",
                        "--gaitpdb", str(gaitpdb_dir), "--users", "1", "--data", str(data)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "held-out row, worst case" in out
    for row in heldout.ROWS:
        assert row.label in out
    assert "real, report fold" in out and "real, tune fold" not in out   # no tune records
    assert "held out: 1 simulated users" in r.stderr


@pytest.mark.parametrize("users", ["-1"])
def test_a_bad_user_count_is_one_line(users):
    r = subprocess.run([sys.executable, "-m", "bridge", "evaluate", "--users", users],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--users" in r.stderr and r.stderr.strip().count("\n") == 0
