"""The figures of docs/hardware.md that come from elsewhere, so they are never typed by hand.

    python tools/hardware_doc.py            # rewrite docs/wiring.svg and the size sentence
    python tools/hardware_doc.py --check    # exit 1 if either is out of date

- ``docs/wiring.svg`` is drawn from the wiring table of docs/hardware.md (the table is the one
  source: the firmware's pins and the sensor map are checked against it by the tests): the
  Arduino's pins on the left, one HX711 per cell, their DOUT lines, the shared SCK, RATE, 5 V
  and GND, and where each cell sits under the two slippers.
- The flash and RAM sentence between ``<!-- size -->`` markers comes from building the
  firmware (``firmware/build.sh``, Debian's Arduino toolchain) and ``avr-size``.

Everything is written atomically.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from html import escape
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "hardware.md"
SVG = ROOT / "docs" / "wiring.svg"
SIZE_RE = re.compile(r"<!-- size -->.*?<!-- /size -->", re.S)

sys.path.insert(0, str(ROOT))


def pin_table(doc: str) -> list[tuple[str, str, str]]:
    """(what, board pin, ATmega pin) of each row of the wiring table."""
    rows = []
    inside = False
    for line in doc.splitlines():
        if line.startswith("| HX711 of cell | board pin |"):
            inside = True
            continue
        if inside:
            if not line.startswith("|"):
                break
            cells = [c.strip() for c in line.strip("|").split("|")]
            if set(cells[0]) <= {"-", " "}:
                continue
            rows.append((cells[0], cells[1], cells[2]))
    if not rows:
        raise SystemExit(f"{DOC}: no wiring table (| HX711 of cell | board pin | ...)")
    return rows


def draw(rows: list[tuple[str, str, str]]) -> str:
    """The wiring diagram as SVG text (deterministic: the same table draws the same bytes)."""
    douts = [(w, b, a) for w, b, a in rows if w.endswith("DOUT")]
    shared = [(w, b, a) for w, b, a in rows if not w.endswith("DOUT")]
    W, row_h, top = 780, 34, 70
    H = top + row_h * len(douts) + 10 + 26 * len(shared) + 20 + 175
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" '
           f'viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="12">',
           '<rect width="100%" height="100%" fill="white"/>',
           '<text x="20" y="24" font-size="16" font-weight="bold">slipper-bridge wiring '
           '(drawn from docs/hardware.md by tools/hardware_doc.py)</text>']
    # the board
    bx, by, bw = 20, top - 20, 150
    bh = row_h * len(douts) + 20 + 26 * len(shared)
    out.append(f'<rect x="{bx}" y="{by}" width="{bw}" height="{bh}" rx="6" fill="#e8f0fe" '
               'stroke="#1a4fa0"/>')
    out.append(f'<text x="{bx + 10}" y="{by + 16}" font-weight="bold">Arduino Nano</text>')
    # one HX711 per cell, its DOUT to its pin
    hx = 330
    for k, (what, board, avr) in enumerate(douts):
        y = top + row_h * k + 14
        cell = what.split(":")[0]
        out.append(f'<text x="{bx + 10}" y="{y + 4}">{escape(board)} ({escape(avr)})</text>')
        out.append(f'<line x1="{bx + bw}" y1="{y}" x2="{hx}" y2="{y}" stroke="#c0392b" '
                   'stroke-width="2"/>')
        out.append(f'<rect x="{hx}" y="{y - 12}" width="170" height="24" rx="4" '
                   'fill="#eafaf1" stroke="#1e8449"/>')
        out.append(f'<text x="{hx + 6}" y="{y + 4}">HX711 {escape(cell)}</text>')
        out.append(f'<line x1="{hx + 170}" y1="{y}" x2="{hx + 210}" y2="{y}" '
                   'stroke="#555"/>')
        out.append(f'<text x="{hx + 216}" y="{y + 4}">load cell</text>')
    # the shared lines: one bus each, along every HX711
    y0 = top + row_h * len(douts) + 10
    colours = ["#8e44ad", "#d35400", "#c0392b", "#2c3e50"]
    for k, (what, board, _avr) in enumerate(shared):
        y = y0 + 26 * k
        c = colours[k % len(colours)]
        out.append(f'<text x="{bx + 10}" y="{y + 4}">{escape(board)}</text>')
        out.append(f'<line x1="{bx + bw}" y1="{y}" x2="{hx - 30 + 8 * k}" y2="{y}" '
                   f'stroke="{c}" stroke-width="2"/>')
        out.append(f'<line x1="{hx - 30 + 8 * k}" y1="{y}" x2="{hx - 30 + 8 * k}" '
                   f'y2="{top + 2}" stroke="{c}" stroke-width="2" stroke-dasharray="4 3"/>')
        out.append(f'<text x="{hx + 220}" y="{y + 4}" fill="{c}">{escape(what)} '
                   '(to every HX711)</text>')
    # where the cells sit: two slippers seen from above, toes up
    sy = y0 + 26 * len(shared) + 20
    for k, (foot, first) in enumerate((("right slipper", 0), ("left slipper", 4))):
        x = 120 + 300 * k
        out.append(f'<rect x="{x}" y="{sy}" width="120" height="150" rx="40" fill="none" '
                   'stroke="#555"/>')
        out.append(f'<text x="{x}" y="{sy - 6}">{foot} (from above, toes up)</text>')
        corners = {"toe-right": (x + 95, sy + 35), "heel-right": (x + 95, sy + 120),
                   "heel-left": (x + 25, sy + 120), "toe-left": (x + 25, sy + 35)}
        for what, _b, _a in douts[first:first + 4]:
            cell = what.split(":")[0]          # "L0 right toe-right"
            label, corner = cell.split()[0], cell.split()[-1]
            cx, cy = corners[corner]
            out.append(f'<circle cx="{cx}" cy="{cy}" r="11" fill="#fdebd0" stroke="#d35400"/>')
            out.append(f'<text x="{cx - 8}" y="{cy + 4}">{escape(label)}</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


def build_sizes() -> str:
    """The size sentence, from a fresh build of the firmware."""
    with tempfile.TemporaryDirectory() as d:
        r = subprocess.run(["bash", str(ROOT / "firmware" / "build.sh"), d, "nano"],
                           capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            raise SystemExit(f"the firmware did not build:\n{r.stdout}{r.stderr}")
        return size_sentence(Path(d) / "slipper.ino.elf")


def size_sentence(elf: Path) -> str:
    r = subprocess.run(["avr-size", "-C", "--mcu=atmega328p", str(elf)], capture_output=True,
                       text=True, timeout=60, check=True)
    flash = re.search(r"Program:\s+(\d+) bytes \(([\d.]+)% Full\)", r.stdout)
    ram = re.search(r"Data:\s+(\d+) bytes \(([\d.]+)% Full\)", r.stdout)
    if not flash or not ram:
        raise SystemExit(f"avr-size said something else:\n{r.stdout}")
    return (f"<!-- size -->It uses {flash.group(1)} bytes of flash ({float(flash.group(2)):.0f} %)"
            f" and {ram.group(1)} bytes of RAM ({float(ram.group(2)):.0f} %) of the "
            "ATmega328P<!-- /size -->")


def main() -> int:
    from bridge.core.atomic import atomic_write_text

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only say whether they are current")
    args = ap.parse_args()
    doc = DOC.read_text(encoding="utf-8")
    svg = draw(pin_table(doc))
    sentence = build_sizes()
    new_doc = SIZE_RE.sub(sentence, doc)
    stale = [p for p, now, want in ((SVG, SVG.read_text() if SVG.exists() else "", svg),
                                    (DOC, doc, new_doc)) if now != want]
    if args.check:
        for p in stale:
            print(f"{p}: out of date (python tools/hardware_doc.py)")
        return 1 if stale else 0
    atomic_write_text(SVG, svg)
    atomic_write_text(DOC, new_doc)
    print(f"{SVG}, {DOC}: {sentence}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
