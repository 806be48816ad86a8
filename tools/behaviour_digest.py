"""What the bridge computes, as one digest per output: run it before and after a change that
must not change behaviour (issue 19's redesign), and compare.

    python3 tools/behaviour_digest.py [--out DIGESTS.txt] [--no-evaluate] [--keep DIR]

It drives the command line only (``python3 -m bridge``), so it works the same on both sides of
a change to the modules:
- ``record`` writes simulated recordings (the tour, walking backward, turning; unpaced, seeded)
  and ``import-gaitpdb`` the real records of ``../shared/data/gaitpdb`` when they are there;
- ``calibrate --walk`` captures a calibration from the simulated slippers;
- ``replay`` runs each recording through every estimator mode, without and with it;
- ``evaluate`` prints its tables (1.5 min; ``--no-evaluate`` leaves it out).

Each output's sha256 is printed as ``NAME  DIGEST``; ``--out`` writes the same lines to a file,
so ``diff before.txt after.txt`` says what changed. Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SIMULATED = (("tour", "sim://tour?paced=0&seed=3"),
             ("walk_backward", "sim://walk_backward?paced=0&seconds=12&seed=5"),
             ("turn_left", "sim://turn_left?paced=0&seconds=8&seed=7"))
MODES = ("paper", "improved")


def _bridge(*args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), SLIPPER_BRIDGE_UI_LANGUAGE="en")
    r = subprocess.run([sys.executable, "-m", "bridge", *args], capture_output=True, text=True,
                       env=env, cwd=ROOT, check=False)
    if r.returncode != 0:
        raise SystemExit(f"behaviour_digest: slipper-bridge {' '.join(args)} failed "
                         f"({r.returncode}): {r.stderr.strip().splitlines()[-1:]}")
    return r


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="also write the digests to this file")
    ap.add_argument("--no-evaluate", action="store_true", help="leave evaluate out")
    ap.add_argument("--keep", type=Path, help="keep the inputs and outputs in this folder")
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data",
                    help="the shared data folder (../shared/data)")
    a = ap.parse_args()
    work = a.keep or Path(tempfile.mkdtemp(prefix="slipper-digest-"))
    work.mkdir(parents=True, exist_ok=True)
    inputs: list[tuple[str, Path]] = []
    for name, url in SIMULATED:
        out = work / f"{name}.csv"
        print(f"record {url}", file=sys.stderr)
        _bridge("record", "--source", url, str(out), "--force")
        inputs.append((name, out))
    for rec in sorted((a.data / "gaitpdb").glob("*_??.txt")):
        out = work / f"{rec.stem}.csv"
        print(f"import-gaitpdb {rec.name}", file=sys.stderr)
        _bridge("import-gaitpdb", str(rec), str(out))
        inputs.append((rec.stem, out))
    # a calibration with a walk (its file has the time it was made in it, so it is not digested;
    # the replays that use it are)
    cal = work / "calibration.json"
    print("calibrate --walk", file=sys.stderr)
    _bridge("calibrate", "--source", "sim://stand?paced=0&seed=3", "--mass", "70",
            "--countdown", "0", "--walk", "--out", str(cal))
    lines = [f"input {name}  {_sha(path.read_bytes())}" for name, path in inputs]
    for name, path in inputs:
        for mode in MODES:
            for with_cal in (False, True):
                out = work / f"{name}.{mode}{'.cal' if with_cal else ''}.out.csv"
                args = ["replay", str(path), "--out", str(out), "--mode", mode]
                if with_cal:
                    args += ["--calibration", str(cal)]
                print(" ".join([args[0], name, *args[3:]]), file=sys.stderr)
                _bridge(*args)
                lines.append(f"replay {name} {mode}{' cal' if with_cal else ''}  "
                             f"{_sha(out.read_bytes())}")
    if not a.no_evaluate:
        print("evaluate (1.5 min)", file=sys.stderr)
        tables = _bridge("evaluate").stdout
        (work / "evaluate.txt").write_text(tables, encoding="utf-8")
        lines.append(f"evaluate  {_sha(tables.encode())}")
    text = "\n".join(lines) + "\n"
    sys.stdout.write(text)
    if a.out is not None:
        a.out.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
