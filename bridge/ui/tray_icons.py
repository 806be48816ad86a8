"""The tray's icons, drawn at run time with Pillow (no image files to ship).

Each state has its own colour and its own shape, so it reads without colour vision too:
running a green disc, paused a blue disc with two bars, no receiver an amber triangle, no device
a grey ring with a slash, calibrating a violet square, error a red disc with a cross.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from bridge.runtime.health import (
    STATE_CALIBRATING,
    STATE_ERROR,
    STATE_NO_DEVICE,
    STATE_NO_RECEIVER,
    STATE_PAUSED,
    STATE_RUNNING,
)

if TYPE_CHECKING:
    from PIL.Image import Image

SIZE = 64
WHITE = (255, 255, 255, 255)
COLOURS: dict[str, tuple[int, int, int]] = {
    STATE_RUNNING: (46, 160, 67),
    STATE_PAUSED: (40, 110, 220),
    STATE_NO_RECEIVER: (230, 160, 20),
    STATE_NO_DEVICE: (128, 128, 128),
    STATE_CALIBRATING: (140, 70, 200),
    STATE_ERROR: (210, 40, 40),
}


def draw_icon(state: str, size: int = SIZE) -> Image:
    """An RGBA image for ``state`` (one of bridge.runtime.health.STATES)."""
    from PIL import Image, ImageDraw

    if state not in COLOURS:
        raise ValueError(f"no icon for state {state!r}")
    img = Image.new("RGBA", (size, size), (0, 0, 0, 0))
    d = ImageDraw.Draw(img)
    c = (*COLOURS[state], 255)
    m = size // 16                          # margin
    box = (m, m, size - 1 - m, size - 1 - m)
    w = max(2, size // 8)                   # stroke width
    if state == STATE_RUNNING:
        d.ellipse(box, fill=c)
    elif state == STATE_PAUSED:
        d.ellipse(box, fill=c)
        bw, bh = size // 8, size * 3 // 8
        for x0 in (size // 2 - bw - size // 16, size // 2 + size // 16):
            d.rectangle((x0, size // 2 - bh // 2, x0 + bw, size // 2 + bh // 2), fill=WHITE)
    elif state == STATE_NO_RECEIVER:
        d.polygon([(size // 2, m), (size - 1 - m, size - 1 - m), (m, size - 1 - m)], fill=c)
        x = size // 2
        d.rectangle((x - w // 2, size * 3 // 8, x + w // 2, size * 11 // 16), fill=WHITE)
        d.rectangle((x - w // 2, size * 12 // 16, x + w // 2, size * 12 // 16 + w), fill=WHITE)
    elif state == STATE_NO_DEVICE:
        d.ellipse(box, outline=c, width=w)
        d.line((size - 1 - 2 * m, 2 * m, 2 * m, size - 1 - 2 * m), fill=c, width=w)
    elif state == STATE_CALIBRATING:
        d.rectangle(box, fill=c)
        d.rectangle((size * 3 // 8, size * 3 // 8, size * 5 // 8, size * 5 // 8), fill=WHITE)
    else:   # error
        d.ellipse(box, fill=c)
        a, b = size * 5 // 16, size * 11 // 16
        d.line((a, a, b, b), fill=WHITE, width=w)
        d.line((a, b, b, a), fill=WHITE, width=w)
    return img


def dominant_colour(img: Image) -> tuple[int, int, int]:
    """The commonest colour that is neither transparent, black nor white (tests, diagnostics)."""
    counts: dict[tuple[int, int, int], int] = {}
    data = img.convert("RGBA").tobytes()
    for i in range(0, len(data), 4):
        r, g, b, a = data[i:i + 4]
        if a < 128 or (r, g, b) in ((0, 0, 0), (255, 255, 255)):
            continue
        counts[(r, g, b)] = counts.get((r, g, b), 0) + 1
    if not counts:
        raise ValueError("the image has no coloured pixels")
    return max(counts, key=counts.__getitem__)
