"""The user's language: gettext catalogues, chosen from the system or the config (issue 20).

Every message a user reads goes through ``_`` (or ``ngettext`` when it counts something), with
named placeholders filled in after translation, so a translation can put them in its own
order: ``_("Starting in {seconds} s").format(seconds=3)``. Logs stay English: they are for bug
reports.

The catalogues are standard gettext ones: ``bridge/locale/<lang>/LC_MESSAGES/slipper_bridge.po``
(edited, reviewed) and the ``.mo`` compiled from it, installed with the package. Babel extracts,
updates and compiles them (``python3 tools/i18n.py``); at run time the standard library's
``gettext`` reads the ``.mo``, so running the bridge needs nothing more. English is the source
language and the fallback for anything a catalogue lacks.

The language is, in order: the config's ``[ui] language`` when it names one; on Windows the
user's display language (``GetUserDefaultUILanguage``, as Windows' own programs follow it);
elsewhere ``LANGUAGE``, ``LC_ALL``, ``LC_MESSAGES`` and ``LANG``, as gettext reads them.
"""

from __future__ import annotations

import contextlib
import functools
import gettext as _gettext
import locale
import os
import sys
import threading
from collections.abc import Iterator
from importlib import resources

DOMAIN = "slipper_bridge"
SOURCE_LANGUAGE = "en"
LANGUAGES = ("en", "ja")       # what the bridge speaks; the config's "auto" picks among them
AUTO = "auto"

_translations: _gettext.NullTranslations = _gettext.NullTranslations()
_language = SOURCE_LANGUAGE
# one thread speaking another language for a while (the dashboard's snapshot for a page in the
# browser's language): ``speaking``
_local = threading.local()
_speaking = 0               # blocks in ``speaking`` now, any thread: 0 keeps ``_`` at its cost
_speaking_lock = threading.Lock()


def locale_dir() -> str:
    """Where the compiled catalogues are (inside the installed package)."""
    return str(resources.files("bridge") / "locale")


def _base(tag: str) -> str | None:
    """'ja_JP.UTF-8' -> 'ja'; None for an empty, C or POSIX locale."""
    tag = tag.strip().split(".")[0].split("@")[0].replace("-", "_")
    if not tag or tag.upper() in ("C", "POSIX"):
        return None
    return tag.split("_")[0].lower()


def _windows_ui_language() -> str | None:
    try:
        import ctypes

        lcid = ctypes.windll.kernel32.GetUserDefaultUILanguage()  # type: ignore[attr-defined]
    except (AttributeError, OSError):
        return None
    return locale.windows_locale.get(lcid)


def system_languages(environ: dict[str, str] | None = None,
                     platform: str = sys.platform) -> list[str]:
    """The user's languages, most wanted first, as base codes ('ja', 'en', ...)."""
    env = os.environ if environ is None else environ
    found: list[str] = []
    tags: list[str] = []
    if platform == "win32":
        ui = _windows_ui_language()
        if ui:
            tags.append(ui)
    # gettext's own order: LANGUAGE is a list, the others one locale each; the first set wins
    for var in ("LANGUAGE", "LC_ALL", "LC_MESSAGES", "LANG"):
        value = env.get(var, "")
        if value:
            tags.extend(value.split(":") if var == "LANGUAGE" else [value])
            if var != "LANGUAGE":
                break
    for tag in tags:
        base = _base(tag)
        if base and base not in found:
            found.append(base)
    return found


def choose(setting: str = AUTO, wanted: list[str] | None = None) -> str:
    """The language to speak: ``setting`` if it names one we have, else the first of
    ``wanted`` (the system's, by default) that we have, else English."""
    if setting != AUTO:
        if setting not in LANGUAGES:
            raise ValueError(f"unknown language {setting!r}; choose one of "
                             f"{', '.join((AUTO, *LANGUAGES))}")
        return setting
    for lang in system_languages() if wanted is None else wanted:
        if lang in LANGUAGES:
            return lang
    return SOURCE_LANGUAGE


@functools.cache
def translations(lang: str) -> _gettext.NullTranslations:
    """The catalogue of ``lang`` (English: none), with English behind anything it lacks."""
    if lang == SOURCE_LANGUAGE:
        return _gettext.NullTranslations()
    return _gettext.translation(DOMAIN, locale_dir(), languages=[lang], fallback=True)


def set_language(setting: str = AUTO) -> str:
    """Speak ``setting`` ("auto": the system's) from now on; returns the language chosen."""
    global _translations, _language
    _language = choose(setting)
    _translations = translations(_language)
    _translate_argparse()
    return _language


def language() -> str:
    """The user's language (the bridge's own, set by ``set_language``)."""
    return _language


def current() -> str:
    """The language this thread speaks now: a ``speaking`` block's, else the user's."""
    if _speaking:
        return getattr(_local, "language", None) or _language
    return _language


@contextlib.contextmanager
def speaking(lang: str) -> Iterator[None]:
    """Within the block, this thread's ``_`` and ``ngettext`` speak ``lang`` (one of
    ``LANGUAGES``); other threads and the rest of the program keep the user's language."""
    global _speaking
    before = getattr(_local, "translations", None)
    before_lang = getattr(_local, "language", None)
    _local.translations = translations(lang)
    _local.language = lang
    with _speaking_lock:
        _speaking += 1
    try:
        yield
    finally:
        _local.translations = before
        _local.language = before_lang
        with _speaking_lock:
            _speaking -= 1


def _current() -> _gettext.NullTranslations:
    if _speaking:
        return getattr(_local, "translations", None) or _translations
    return _translations


def _(message: str) -> str:
    """``message`` in the user's language."""
    return _current().gettext(message)


def ngettext(singular: str, plural: str, n: int) -> str:
    """The form of a counted message that suits ``n``, in the user's language."""
    return _current().ngettext(singular, plural, n)


def N_(message: str) -> str:
    """Mark ``message`` for translation where it is defined; ``_`` translates it where it is
    shown (a table of instructions, say)."""
    return message


def Nn_(singular: str, plural: str) -> tuple[str, str]:
    """Mark a counted message for translation where it is defined (``ngettext`` shows it)."""
    return singular, plural


# argparse's own words (usage:, options, ...) come from its module's gettext calls. Python has
# no Japanese catalogue for them, so ours carries them (see ARGPARSE_MESSAGES) and argparse is
# pointed at it: the standard way to translate argparse, short of replacing its formatter.
ARGPARSE_MESSAGES = (
    N_("usage: "),
    N_("positional arguments"),
    N_("options"),
    N_("show this help message and exit"),
    N_("%(prog)s: error: %(message)s\n"),
    N_("the following arguments are required: %s"),
    N_("unrecognized arguments: %s"),
    N_("expected one argument"),
    N_("invalid choice: %(value)r (choose from %(choices)s)"),
    N_("argument %(argument_name)s: %(message)s"),
    N_("not allowed with argument %s"),
    N_("ambiguous option: %(option)s could match %(matches)s"),
    N_("invalid %(type)s value: %(value)r"),
    N_("one of the arguments %s is required"),
    N_("ignored explicit argument %r"),
    N_("unexpected option string: %s"),
    N_("show program's version number and exit"),
    N_("subcommands"),
    N_("expected at most one argument"),
    N_("expected at least one argument"),
    Nn_("expected %s argument", "expected %s arguments"),
)


def _translate_argparse() -> None:
    import argparse

    argparse._ = _  # type: ignore[attr-defined]
    argparse.ngettext = ngettext  # type: ignore[attr-defined]


# -- laying translated text out -----------------------------------------------------------------
# Japanese takes two terminal cells a character and has no spaces to break at: a line may break
# between any two such characters, but not before closing punctuation.
_NO_LINE_START = set("、。，．）」』】〕！？：；ー・")


def wrap_cells(text: str, width: int) -> list[str]:
    """``text`` in lines of at most ``width`` terminal cells (East Asian wide characters count
    two), breaking at spaces and between wide characters; one word longer than a line stays
    whole."""
    import re

    from rich.cells import cell_len

    text = re.sub(r"\s+", " ", text).strip()
    tokens = re.findall(r"[^\s\u2e80-\u9fff\u3000-\u30ff\uff00-\uffef]+\s?|.\s?", text)
    lines: list[str] = []
    line = ""
    for tok in tokens:
        candidate = line + tok
        if line and cell_len(candidate.rstrip()) > width and tok[0] not in _NO_LINE_START:
            lines.append(line.rstrip())
            line = tok.lstrip()
        else:
            line = candidate
    if line.strip():
        lines.append(line.rstrip())
    return lines


# -- warnings among the lines a command prints ------------------------------------------------
def warning_line(message: str) -> str:
    """``message`` as a warning line ("warning: ..."; the command line prints those to
    stderr)."""
    return _("warning: {message}").format(message=message)


def is_warning(line: str) -> bool:
    """Whether ``line`` is a warning line, in English or in the user's language."""
    return line.startswith(("warning:", warning_line("").strip()))


def fill_cells(text: str, width: int, initial_indent: str = "", subsequent_indent: str = "",
               break_on_hyphens: bool = True) -> str:
    """``textwrap.fill`` for English, as ever; text with wide characters folded by display
    width (``wrap_cells``), its first line after ``initial_indent`` and its leading spaces."""
    if text.isascii():
        import textwrap

        return textwrap.fill(text, width, initial_indent=initial_indent,
                             subsequent_indent=subsequent_indent,
                             break_on_hyphens=break_on_hyphens)
    from rich.cells import cell_len

    lead = initial_indent + text[:len(text) - len(text.lstrip())]
    folded = wrap_cells(text, width - cell_len(subsequent_indent)) or [""]
    return "\n".join([lead + folded[0], *(subsequent_indent + f for f in folded[1:])])


def ljust_cells(text: str, width: int) -> str:
    """``text`` padded on the right to ``width`` terminal cells (a wide character is two)."""
    from rich.cells import cell_len

    return text + " " * max(0, width - cell_len(text))


def rjust_cells(text: str, width: int) -> str:
    """``text`` padded on the left to ``width`` terminal cells."""
    from rich.cells import cell_len

    return " " * max(0, width - cell_len(text)) + text


def accept_languages(header: str) -> list[str]:
    """The languages of an HTTP ``Accept-Language`` header, most wanted first, as base codes
    ("ja-JP,ja;q=0.9,en;q=0.8" -> ["ja", "en"]); a malformed part is skipped. A few lines of
    RFC 9110 ranges, not a library: Babel's negotiation takes the list, not the header."""
    ranked: list[tuple[float, int, str]] = []
    for i, part in enumerate(header.split(",")[:32]):
        tag, _sep, params = part.strip().partition(";")
        q = 1.0
        if params.strip().startswith("q="):
            try:
                q = float(params.strip()[2:])
            except ValueError:
                continue
        base = _base(tag) if tag.strip() != "*" else None
        if base and q > 0:
            ranked.append((-q, i, base))
    out: list[str] = []
    for _q, _i, base in sorted(ranked):
        if base not in out:
            out.append(base)
    return out


def catalogue(lang: str, messages: tuple[str, ...]) -> dict[str, str]:
    """``messages`` in ``lang`` (each its own English where the catalogue lacks it)."""
    t = translations(lang)
    return {m: t.gettext(m) for m in messages}
