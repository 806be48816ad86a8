"""Issue 18: what docs/hardware.md shows comes from the sources, not from typing: the wiring
diagram from its pin table, the pin table from the firmware, the sensor map's cell names, and
the flash and RAM figures from the real build (Debian's Arduino toolchain, as CI builds it)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import hardware_doc  # noqa: E402

from bridge.core.layout import SLIPPERS  # noqa: E402


def test_the_wiring_diagram_is_drawn_from_the_pin_table():
    doc = hardware_doc.DOC.read_text(encoding="utf-8")
    rows = hardware_doc.pin_table(doc)
    assert hardware_doc.SVG.read_text() == hardware_doc.draw(rows), \
        "docs/wiring.svg is stale: python tools/hardware_doc.py"
    svg = hardware_doc.SVG.read_text()
    for what, board, avr in rows:
        assert board in svg
        if what.endswith("DOUT"):
            assert what.split(":")[0] in svg and avr in svg


def test_the_pin_table_is_the_firmwares():
    doc = hardware_doc.DOC.read_text(encoding="utf-8")
    rows = hardware_doc.pin_table(doc)
    dout = [r for r in rows if r[0].endswith("DOUT")]
    # channel k is cell Lk, in the sensor map's order
    assert [r[0].split()[0] for r in dout] == list(SLIPPERS.names)
    ino = (ROOT / "firmware" / "slipper" / "slipper.ino").read_text()
    # the firmware reads channels 0..5 on PC0..PC5 and 6, 7 on PB0, PB1; SCK PD2, RATE PD3
    assert "#define PORTC_MASK 0x3Fu" in ino and "#define PORTB_MASK 0x03u" in ino
    assert [r[2] for r in dout] == ["PC0", "PC1", "PC2", "PC3", "PC4", "PC5", "PB0", "PB1"]
    pins = {r[0].split(":")[1].strip(): r[2] for r in rows if not r[0].endswith("DOUT")
            and ":" in r[0] and r[2]}
    assert pins["SCK (PD_SCK)"] == "PD2" and "_BV(PD2)" in ino
    assert pins["RATE"] == "PD3" and "_BV(PD3)" in ino


def test_the_flash_and_ram_figures_are_the_builds(firmware_elf):
    doc = hardware_doc.DOC.read_text(encoding="utf-8")
    written = re.search(r"<!-- size -->.*?<!-- /size -->", doc, re.S)
    assert written is not None
    assert written.group(0) == hardware_doc.size_sentence(firmware_elf), \
        "the size sentence is stale: python tools/hardware_doc.py"


def test_a_bluetooth_speed_builds_into_the_firmware(native_build_dir, firmware_elf):
    # SLIPPER_BAUD reaches the sketch: the UART's baud register differs from the default's
    out = native_build_dir / "bt"
    r = subprocess.run(["bash", str(ROOT / "firmware" / "build.sh"), str(out), "nano"],
                       capture_output=True, text=True, timeout=600,
                       env={**__import__("os").environ, "SLIPPER_BAUD": "57600"})
    assert r.returncode == 0, r.stderr
    assert (out / "slipper.ino.elf").read_bytes() != firmware_elf.read_bytes()
    bad = subprocess.run(["bash", str(ROOT / "firmware" / "build.sh"), str(out), "nano"],
                         capture_output=True, text=True, timeout=60,
                         env={**__import__("os").environ, "SLIPPER_BAUD": "fast"})
    assert bad.returncode == 2 and "expected a whole number" in bad.stderr
