"""A block of lines redrawn in place on a terminal: the status panel of ``run``, the demo's and
the mock VRChat's live views.

Drawn with rich's ``Live``, the library the Python ecosystem uses for this: it measures the
terminal at every refresh (so a resized window is redrawn to its new width), moves the cursor
by screen rows rather than by the lines it was given, and speaks to Windows consoles too. Every
line is cut to the width with an ellipsis and never wraps: a wrapped line is two screen rows,
and a redraw that counts one leaves a trail of copies behind (issue 18: the 220-260 character
status line did that at 100 and 120 columns). A block taller than the terminal is cropped.
When the stream is not a terminal nothing is drawn; the callers print their plain summaries.

One thing ``Live`` cannot know: a terminal made narrower reflows the block already on screen,
so a line that filled the old width now takes two or more rows, and ``Live`` moves back over
only as many rows as it drew lines (measured in tmux going from 120 to 80 columns: one stale
row left behind per full line). ``draw`` tells it how many rows the old block takes at the new
width before it redraws (``LiveRender._shape``, rich's own record of what it drew).
"""

from __future__ import annotations

import sys
from typing import Any, TextIO


class LiveBlock:
    def __init__(self, stream: TextIO | None = None, force: bool = False) -> None:
        self.stream = stream or sys.stdout
        self.enabled = force or (hasattr(self.stream, "isatty") and self.stream.isatty())
        self._live: Any = None
        self._console: Any = None      # rich's Console and Live, from the first draw
        self._drawn: list[int] = []     # the cells of each line last drawn ...
        self._drawn_width = 0           # ... at this terminal width

    def _start(self) -> None:
        from rich.console import Console
        from rich.live import Live

        # highlight off: the values are data, not code; soft_wrap off: lines are cut
        self._console = Console(file=self.stream, highlight=False, soft_wrap=False)
        self._live = Live(console=self._console, auto_refresh=False, transient=False,
                          redirect_stdout=False, redirect_stderr=False,
                          vertical_overflow="crop")
        self._live.start()

    def draw(self, text: str) -> None:
        if not self.enabled:
            return
        from rich.cells import cell_len
        from rich.console import Group
        from rich.text import Text

        if self._live is None:
            self._start()
        assert self._live is not None and self._console is not None
        width = self._console.size.width
        if self._drawn and width < self._drawn_width:
            # the old block, as the narrower terminal reflowed it
            rows = sum(max(1, -(-n // width)) for n in self._drawn)
            render = getattr(self._live, "_live_render", None)
            shape = getattr(render, "_shape", None)
            if shape is not None:
                render._shape = (shape[0], rows)  # type: ignore[union-attr]
        raw = text.splitlines()
        lines = [Text(line, no_wrap=True, overflow="ellipsis") for line in raw]
        self._live.update(Group(*lines), refresh=True)
        self._drawn = [min(cell_len(line), width) for line in raw]
        self._drawn_width = width

    def clear(self) -> None:
        """Remove the block from the screen (the next draw starts a new one)."""
        if self._live is not None:
            self._live.transient = True
            self._live.stop()
            self._live = None
            self._drawn = []

    def close(self) -> None:
        """Leave the last block on the screen, the cursor below it."""
        if self._live is not None:
            self._live.stop()
            self._live = None
            self._drawn = []
