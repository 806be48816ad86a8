"""The simulator's realism options (issue 8): roll-over, heel wobble, drift, asymmetry. They are
checked against what real walking shows (PhysioNet gaitpdb), so an evaluation on the simulator
is not easier than reality; and the paper's estimator shows on them the false turns it shows on
real data."""

from __future__ import annotations

import numpy as np
import pytest

from bridge.core.errors import ConfigError
from bridge.sources import open_source
from bridge.sources.sim_model import Realism
from tests.helpers import run_sim, sim_frames


def _diagonal_fractions(values: np.ndarray, foot_kg: float) -> tuple[float, float]:
    """Mean eq-12 diagonal load difference over a foot's load, per foot, during stance."""
    out = []
    for sl in (slice(0, 4), slice(4, 8)):
        tr, hr, hl, tl = values[:, sl].T
        total = tr + hr + hl + tl
        stance = total > 0.3 * foot_kg
        d = ((tr + hl) - (hr + tl)) / 2.0
        out.append(float(np.mean(d[stance] / total[stance])))
    return out[0], out[1]


def test_off_by_default_the_scenarios_are_unchanged():
    plain = sim_frames("walk_forward", 4.0)
    explicit = sim_frames("walk_forward", 4.0, realism=Realism())
    assert [f.values for f in plain] == [f.values for f in explicit]


def test_rollover_looks_like_real_walking(gaitpdb_dir):
    from bridge.offline.gaitpdb import load_record

    real = []
    for path in sorted(gaitpdb_dir.glob("*_??.txt")):
        rec = load_record(path)
        real.append(_diagonal_fractions(rec.loads_kg, rec.mass_kg / 2))
    sim = np.array([f.values for f in sim_frames("walk_forward", 20.0,
                                                 realism=Realism(rollover=1.0))])
    r, lf = _diagonal_fractions(sim, 35.0)
    # real feet: the right foot's diagonal reads negative, the left's positive...
    assert all(rr < 0 < ll for rr, ll in real)
    assert r < 0 < lf
    # ...of a size within what the records show, and of opposite sign (the common mode small)
    lo = min(min(-rr, ll) for rr, ll in real)
    hi = max(max(-rr, ll) for rr, ll in real)
    assert lo * 0.8 <= -r <= hi * 1.2 and lo * 0.8 <= lf <= hi * 1.2
    assert abs(r + lf) / 2 < 0.005


def test_asymmetry_and_wobble_shape_the_loads():
    r, lf = _diagonal_fractions(np.array([f.values for f in sim_frames(
        "walk_forward", 20.0, realism=Realism(rollover=1.0, asymmetry=0.3))]), 35.0)
    assert -r > 1.5 * lf > 0                      # the right foot rolls over harder
    wob = np.array([f.values for f in sim_frames("walk_backward", 10.0,
                                                 realism=Realism(wobble=0.05))])
    tr, hr, hl, tl = wob[:, 0:4].T
    frac = ((tr + hl) - (hr + tl)) / 2.0 / (tr + hr + hl + tl).clip(min=1.0)
    assert np.std(frac) > 0.01 and abs(np.mean(frac)) < 0.01    # rocking, not a twist


def test_drift_creeps_each_cell():
    from bridge.sources.sim_model import ACTIVITIES, SimModel

    model = SimModel(noise_kg=0.0, realism=Realism(drift_kg_per_min=0.5))
    empty = ACTIVITIES["empty"]                   # nobody on the slippers: only the zero moves
    for t in range(0, 11):                        # the user steps off
        first = np.array(model.sample(float(t), empty))
    for t in range(11, 131):
        last = np.array(model.sample(float(t), empty))
    moved = last - first
    assert np.allclose(np.abs(moved), 0.5 * 120 / 60.0, rtol=0.01)
    assert len(set(np.sign(moved))) == 2          # some up, some down


def test_the_paper_mode_turns_by_itself_on_realistic_walking():
    """The baseline's weakness, reproduced: an asymmetric roll-over (real users are not
    symmetric) turns the paper's avatar on a straight walk, as on the real records."""
    frames = run_sim("walk_forward", 30.0, realism=Realism(rollover=1.0, asymmetry=0.3),
                     mode="paper")
    drift_per_min = abs(frames[-1].heading_deg - frames[0].heading_deg) * 2.0
    assert drift_per_min > 100.0


def test_url_options():
    with open_source("sim://walk_forward?rollover=1&wobble=0.02&asymmetry=-0.2&paced=0"
                     "&seconds=1") as src:
        assert src.model.realism == Realism(rollover=1.0, wobble=0.02, asymmetry=-0.2)
    with pytest.raises(ConfigError, match="rollover"):
        open_source("sim://walk_forward?rollover=9")
