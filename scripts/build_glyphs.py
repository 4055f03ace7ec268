"""Write the map's label glyphs: signed distance fields of DejaVu Sans as MapLibre glyph PBFs.

MapLibre GL draws text from ``{fontstack}/{start}-{end}.pbf`` files of 256 code points each
(the format of mapbox/glyph-pbf-composite's ``glyphs.proto``: ``glyphs { stacks { name,
range, glyphs { id, bitmap, width, height, left, top, advance } } }``). Each glyph's bitmap
is a signed distance field of the glyph drawn at 24 px with a 3 px border: byte =
255 - 255 * (d / 8 + 0.25), d the distance to the outline in pixels, positive outside
(the encoding of mapbox/tiny-sdf, which MapLibre reads with its edge at 192/256).

The outline is drawn with Pillow at 4x (96 px) and the distances measured there with
SciPy's exact Euclidean distance transform, then sampled at the centres of the 24 px grid.

Run once; the output is committed under app/static/vendor/glyphs/ (the fonts are Debian's
``fonts-dejavu-core``; their licence is copied beside the glyphs)::

    .venv/bin/python scripts/build_glyphs.py
"""

from __future__ import annotations

import math
import shutil
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gis.pbf import field_bytes, field_varint  # noqa: E402

FONT_DIR = Path("/usr/share/fonts/truetype/dejavu")
STACKS = {"DejaVu Sans Book": "DejaVuSans.ttf", "DejaVu Sans Bold": "DejaVuSans-Bold.ttf"}
#: Basic Latin + Latin-1, Latin Extended-A (Catalan, Central European), punctuation.
RANGES = (0, 256, 8192)
SIZE_PX = 24
BORDER_PX = 3
RADIUS_PX = 8.0
CUTOFF = 0.25
OVERSAMPLE = 4
OUT = Path(__file__).resolve().parents[1] / "app" / "static" / "vendor" / "glyphs"


def _sint(number: int, value: int) -> bytes:
    return field_varint(number, (value << 1) ^ (value >> 63))


def glyph_message(font, code: int) -> bytes | None:
    from PIL import Image, ImageDraw
    from scipy.ndimage import distance_transform_edt

    ch = chr(code)
    advance = round(font.getlength(ch) / OVERSAMPLE)
    x0, t, r, b = font.getbbox(ch, anchor="ls")  # at 4x, t < 0 above the baseline
    if r <= x0 or b <= t:
        body = field_varint(1, code) + field_varint(3, 0) + field_varint(4, 0)
        return body + _sint(5, 0) + _sint(6, 0) + field_varint(7, advance)
    left = math.floor(x0 / OVERSAMPLE)
    top = math.ceil(-t / OVERSAMPLE)  # pixels above the baseline
    width = math.ceil(r / OVERSAMPLE) - left
    height = top + math.ceil(b / OVERSAMPLE)
    pad = BORDER_PX
    w_px, h_px = (width + 2 * pad) * OVERSAMPLE, (height + 2 * pad) * OVERSAMPLE
    img = Image.new("L", (w_px, h_px), 0)
    ImageDraw.Draw(img).text(
        ((pad - left) * OVERSAMPLE, (pad + top) * OVERSAMPLE), ch, font=font, fill=255, anchor="ls"
    )
    inside = np.asarray(img) >= 128
    d_out = distance_transform_edt(~inside)
    d_in = distance_transform_edt(inside)
    d = (d_out - d_in) / OVERSAMPLE  # [px at 24 px], positive outside
    c = OVERSAMPLE // 2
    d = d[c::OVERSAMPLE, c::OVERSAMPLE][: height + 2 * pad, : width + 2 * pad]
    sdf = np.clip(np.rint(255 - 255 * (d / RADIUS_PX + CUTOFF)), 0, 255).astype(np.uint8)
    body = field_varint(1, code) + field_bytes(2, sdf.tobytes())
    body += field_varint(3, width) + field_varint(4, height)
    # top as glyph PBFs give it: from the line's top, the font's ascender above the baseline
    body += _sint(5, left) + _sint(6, top - SIZE_PX) + field_varint(7, advance)
    return body


def main() -> None:
    from PIL import ImageFont

    OUT.mkdir(parents=True, exist_ok=True)
    for stack, file in STACKS.items():
        from fontTools.ttLib import TTFont

        # the basic layout: one glyph at a time, no shaping (MapLibre places the glyphs)
        font = ImageFont.truetype(
            str(FONT_DIR / file), SIZE_PX * OVERSAMPLE, layout_engine=ImageFont.Layout.BASIC
        )
        cmap = set(TTFont(str(FONT_DIR / file)).getBestCmap())
        folder = OUT / stack
        folder.mkdir(exist_ok=True)
        for start in RANGES:
            rng = f"{start}-{start + 255}"
            body = field_bytes(1, stack.encode()) + field_bytes(2, rng.encode())
            n = 0
            for code in range(start, start + 256):
                if code not in cmap or code < 32:
                    continue  # what the font lacks (and control codes) MapLibre leaves blank
                g = glyph_message(font, code)
                if g is not None:
                    body += field_bytes(3, g)
                    n += 1
            (folder / f"{rng}.pbf").write_bytes(field_bytes(1, body))
            print(f"{stack} {rng}: {n} glyphs")
    shutil.copy("/usr/share/doc/fonts-dejavu-core/copyright", OUT / "LICENSE-DejaVu.txt")


if __name__ == "__main__":
    main()
