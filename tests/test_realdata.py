"""Real walking (PhysioNet gaitpdb, read from ../shared): contact detection against the record's
own per-foot force totals, and the step count. Skipped when the data are absent (not in CI)."""

import csv
import subprocess
import sys

import numpy as np
import pytest

from bridge.offline.gaitpdb import load_record
from bridge.offline.replay import estimate_rows
from tests.conftest import GAITPDB_RECORDS
from tests.helpers import onsets

pytestmark = pytest.mark.realdata

# Reference contact: the record's own foot total above 5 % of body weight.
REFERENCE_FRACTION = 0.05


def onset_indices(a: np.ndarray) -> np.ndarray:
    return np.flatnonzero(a[1:] & ~a[:-1]) + 1


@pytest.fixture(scope="module", params=GAITPDB_RECORDS)
def replayed(request, gaitpdb_dir):
    rec = load_record(gaitpdb_dir / f"{request.param}.txt")
    frames = list(estimate_rows(rec.rows()))
    return rec, frames


def test_contact_agrees_with_the_recorded_foot_totals(replayed):
    rec, frames = replayed
    for foot, total in (("r", rec.total_right_kg), ("l", rec.total_left_kg)):
        ours = np.array([getattr(f, f"contact_{foot}") for f in frames])
        ref = total > REFERENCE_FRACTION * rec.mass_kg
        agreement = float(np.mean(ours == ref))
        assert agreement > 0.93, f"{rec.name} {foot}: {agreement:.3f}"


def test_step_count_and_onset_lag(replayed):
    rec, frames = replayed
    for foot, total in (("r", rec.total_right_kg), ("l", rec.total_left_kg)):
        ours = onset_indices(np.array([getattr(f, f"contact_{foot}") for f in frames]))
        ref = onset_indices(total > REFERENCE_FRACTION * rec.mass_kg)
        assert abs(len(ours) - len(ref)) <= max(2, 0.03 * len(ref)), (len(ours), len(ref))
        # each heel strike is found within 100 ms of the reference onset
        lags = np.array([ours[np.searchsorted(ours, i)] - i for i in ref
                         if np.searchsorted(ours, i) < len(ours)]) / 100.0
        assert np.median(lags) <= 0.06 and np.percentile(lags, 90) <= 0.1


def test_import_and_replay_commands_on_a_real_record(tmp_path, gaitpdb_dir):
    rec_csv, out = tmp_path / "ju.csv", tmp_path / "ju_est.csv"
    run = [sys.executable, "-m", "bridge"]
    r = subprocess.run([*run, "import-gaitpdb", str(gaitpdb_dir / "JuCo01_01.txt"), str(rec_csv)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([*run, "replay", str(rec_csv), "--out", str(out)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(out.open()))
    rec = load_record(gaitpdb_dir / "JuCo01_01.txt")
    assert len(rows) == len(rec.t_s)
    steps = onsets([row["contact_r"] == "1" for row in rows])
    reference = len(onset_indices(rec.total_right_kg > REFERENCE_FRACTION * rec.mass_kg))
    assert abs(steps - reference) <= 2 and reference > 30   # 44 right heel strikes in 53 s
