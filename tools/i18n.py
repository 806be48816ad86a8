"""The translation catalogues, with Babel: extract, update, compile and check (issue 20).

    python3 tools/i18n.py extract    # bridge/**/*.py -> bridge/locale/slipper_bridge.pot
    python3 tools/i18n.py update     # the template -> each language's .po (new entries empty)
    python3 tools/i18n.py compile    # each .po -> its .mo, installed with the package
    python3 tools/i18n.py check      # what the tests check: complete, placeholders, .mo current

The usual round: mark a message with ``_`` in the code, run ``extract`` and ``update``,
translate the new entries in ``bridge/locale/ja/LC_MESSAGES/slipper_bridge.po`` (a .po editor
or by hand), run ``compile`` and commit the .po and the .mo. ``check`` fails (exit 1, one line
per problem) on an entry with no translation, a fuzzy one, one whose placeholders differ from
the English, an entry the code no longer has, one the code has and the catalogue lacks, or a
.mo that is not the compiled .po.
"""

from __future__ import annotations

import io
import re
import sys
from pathlib import Path

from babel.messages.catalog import Catalog
from babel.messages.extract import extract_from_dir
from babel.messages.mofile import write_mo
from babel.messages.pofile import read_po, write_po

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "bridge"
LOCALE = PACKAGE / "locale"
DOMAIN = "slipper_bridge"
TEMPLATE = LOCALE / f"{DOMAIN}.pot"
LANGUAGES = ("ja",)
KEYWORDS = {"_": None, "N_": None, "ngettext": (1, 2), "Nn_": (1, 2)}
PROJECT = "slipper-bridge"
# {name}, {name!r}, {name:.1f}; %s, %r, %(name)s (argparse's)
PLACEHOLDER = re.compile(r"\{[^{}]*\}|%\([a-z_]+\)[sdr]|%[sdr]")


def _rel(path: Path) -> Path:
    return path.relative_to(ROOT) if path.is_relative_to(ROOT) else path


def po_path(lang: str) -> Path:
    return LOCALE / lang / "LC_MESSAGES" / f"{DOMAIN}.po"


def mo_path(lang: str) -> Path:
    return po_path(lang).with_suffix(".mo")


def extract() -> Catalog:
    """Every marked message of the package, with where it is used."""
    cat = Catalog(project=PROJECT, domain=DOMAIN, charset="utf-8")
    method_map = [("**.py", "python")]
    for filename, lineno, message, comments, context in extract_from_dir(
            str(PACKAGE), method_map, keywords=KEYWORDS, comment_tags=("TRANSLATORS:",)):
        cat.add(message, None, [(f"bridge/{filename}", lineno)], auto_comments=comments,
                context=context)
    return cat


def _write_po(cat: Catalog, path: Path, **kw: object) -> None:
    buf = io.BytesIO()
    write_po(buf, cat, width=96, sort_output=False, omit_header=False, **kw)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_bytes(buf.getvalue())
    tmp.replace(path)


def read(path: Path, locale: str | None = None) -> Catalog:
    with path.open("rb") as f:
        return read_po(f, locale=locale, domain=DOMAIN)


def compiled(cat: Catalog) -> bytes:
    buf = io.BytesIO()
    write_mo(buf, cat, use_fuzzy=False)
    return buf.getvalue()


def cmd_extract() -> int:
    cat = extract()
    _write_po(cat, TEMPLATE, include_lineno=False)
    print(f"{_rel(TEMPLATE)}: {len(cat)} messages")
    return 0


def cmd_update() -> int:
    template = read(TEMPLATE)
    for lang in LANGUAGES:
        path = po_path(lang)
        cat = read(path, lang) if path.exists() else Catalog(locale=lang, domain=DOMAIN,
                                                             project=PROJECT)
        # no fuzzy guesses from similar messages: a guess read as a translation misleads
        cat.update(template, no_fuzzy_matching=True)
        cat.obsolete.clear()
        _write_po(cat, path, include_lineno=False)
        empty = sum(1 for m in cat if m.id and not m.string)
        print(f"{_rel(path)}: {len(cat)} messages, {empty} to translate")
    return 0


def cmd_compile() -> int:
    for lang in LANGUAGES:
        cat = read(po_path(lang), lang)
        tmp = mo_path(lang).with_suffix(".mo.tmp")
        tmp.write_bytes(compiled(cat))
        tmp.replace(mo_path(lang))
        print(f"{_rel(mo_path(lang))}: compiled")
    return 0


def placeholders(text: str) -> list[str]:
    return sorted(PLACEHOLDER.findall(text))


def problems() -> list[str]:
    """What ``check`` reports, one line each."""
    out = []
    code = {m.id if isinstance(m.id, str) else m.id[0]: m for m in extract() if m.id}
    for lang in LANGUAGES:
        path = po_path(lang)
        if not path.exists():
            return [f"{_rel(path)}: missing (python3 tools/i18n.py update)"]
        cat = read(path, lang)
        where = _rel(path)
        have = set()
        for m in cat:
            if not m.id:
                continue
            key = m.id if isinstance(m.id, str) else m.id[0]
            have.add(key)
            if key not in code:
                out.append(f"{where}: {key!r} is no longer in the code (tools/i18n.py update)")
            ids = [m.id] if isinstance(m.id, str) else list(m.id)
            strings = [m.string] if isinstance(m.string, str) else list(m.string)
            if m.fuzzy:
                out.append(f"{where}: {key!r} is fuzzy")
            if not all(strings):
                out.append(f"{where}: {key!r} has no translation")
                continue
            for s in strings:
                if placeholders(s) != placeholders(ids[-1] if len(ids) > 1 else ids[0]):
                    out.append(f"{where}: {key!r}: placeholders {placeholders(ids[0])} in "
                               f"English, {placeholders(s)} in {lang}")
        for key in code:
            if key not in have:
                out.append(f"{where}: {key!r} is in the code but not here (tools/i18n.py "
                           "update)")
        mo = mo_path(lang)
        if not mo.exists() or mo.read_bytes() != compiled(cat):
            out.append(f"{_rel(mo)}: not the compiled .po (tools/i18n.py compile)")
    return out


def cmd_check() -> int:
    found = problems()
    for line in found:
        print(line)
    if not found:
        print("catalogues complete: " + ", ".join(LANGUAGES))
    return 1 if found else 0


COMMANDS = {"extract": cmd_extract, "update": cmd_update, "compile": cmd_compile,
            "check": cmd_check}


def main(argv: list[str]) -> int:
    if len(argv) != 1 or argv[0] not in COMMANDS:
        print(f"usage: python3 tools/i18n.py {{{','.join(COMMANDS)}}}", file=sys.stderr)
        return 2
    return COMMANDS[argv[0]]()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
