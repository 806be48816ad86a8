"""Issue 20: the Japanese user docs are there, linked both ways with the English pages, their
links resolve, and the wiring table a Japanese builder follows has the same pins as the English
one (which tests/test_hardware_doc.py checks against the firmware)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = {"README.ja.md": "README.md", "docs/ja/hardware.md": "docs/hardware.md",
         "docs/ja/vrchat.md": "docs/vrchat.md", "docs/ja/calibration.md": "docs/calibration.md",
         "docs/ja/configuration.md": "docs/configuration.md"}
LINK = re.compile(r"\]\(([^)#\s]+)(#[^)\s]*)?\)")


@pytest.mark.parametrize(("ja", "en"), PAGES.items())
def test_each_japanese_page_and_its_english_one_link_to_each_other(ja, en):
    ja_path, en_path = ROOT / ja, ROOT / en
    text = ja_path.read_text(encoding="utf-8")
    assert any(c > "\u3040" for c in text[:400])           # it is Japanese
    links = {(ja_path.parent / target).resolve() for target, _ in LINK.findall(text)}
    assert en_path.resolve() in links, f"{ja} does not link to {en}"
    back = {(en_path.parent / t).resolve() for t, _ in LINK.findall(en_path.read_text())}
    assert ja_path.resolve() in back, f"{en} does not link to {ja}"


@pytest.mark.parametrize("ja", PAGES)
def test_the_links_of_a_japanese_page_resolve(ja):
    path = ROOT / ja
    for target, anchor in LINK.findall(path.read_text(encoding="utf-8")):
        if target.startswith(("http://", "https://")):
            continue
        dest = (path.parent / target).resolve()
        assert dest.exists(), f"{ja}: {target} does not exist"
        if anchor and dest.suffix == ".md":
            heads = {re.sub(r"[^a-z0-9 -]", "", h.lower()).strip().replace(" ", "-")
                     for h in re.findall(r"^#+ (.+)$", dest.read_text(encoding="utf-8"), re.M)}
            assert anchor[1:] in heads, f"{ja}: {target}{anchor}: no such heading"


def _pins(page: str) -> list[tuple[str, str]]:
    rows = []
    for line in (ROOT / page).read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and re.fullmatch(r"(D\d+|A\d|5V|GND)", cells[1]):
            rows.append((cells[1], cells[2]))
    return rows


def test_the_japanese_wiring_table_has_the_english_pins():
    en = _pins("docs/hardware.md")
    assert len(en) == 12
    assert _pins("docs/ja/hardware.md") == en
