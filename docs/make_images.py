"""Copy the pictures of the docs site from the outputs of ``make demo``, shrunk.

Run by ``make docs-img`` after ``make demo``: every picture under ``docs/img/`` is an output of
the real commands (``frog run --annotate``, ``frog eval -o``, ``frog disparity``, ...), scaled
to at most ``width`` px and written as PNG; a picture over 200 KB is reduced to a palette of
256 colours (128, 64 if still too large). It lives beside the pages it feeds
(``mkdocs.yml`` excludes it from the site).

Usage: python docs/make_images.py [DEMO_OUT] [IMG_DIR]   (defaults: out/demo, docs/img)
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import cv2
from PIL import Image

MAX_BYTES = 200_000
# docs/img name <- (path under the demo's output folder, largest width in px)
PICTURES = {
    "run.png": ("run/frames/000017.png", 960),
    "per-frame.png": ("eval-run/per-frame.png", 810),
    "rectified.png": ("rectified/preview/left01.png", 960),
    "disparity.png": ("disparity/left01.png", 640),
    "ground.png": ("floor/ground.preview.png", 640),
    "fit.png": ("faces/annotated/2008_002079.jpg", 640),
    "ced.png": ("eval-faces/ced.png", 640),
    "miss_rate_fppw.png": ("peds/eval-windows/miss_rate_fppw.png", 600),
}


def shrink(source: Path, target: Path, width: int) -> int:
    """Write ``source`` as a PNG at most ``width`` px wide (and under MAX_BYTES); its size."""
    image = cv2.imread(str(source), cv2.IMREAD_COLOR)
    if image is None:
        raise SystemExit(f"{source}: missing or unreadable; run make demo first")
    if image.shape[1] > width:
        height = round(image.shape[0] * width / image.shape[1])
        image = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
    picture = Image.fromarray(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
    buffer = io.BytesIO()
    picture.save(buffer, "PNG", optimize=True)
    for colours in (256, 128, 64):
        if buffer.tell() <= MAX_BYTES:
            break
        buffer = io.BytesIO()
        # the octree keeps the few saturated colours of the drawings (median cut greys them)
        picture.quantize(colours, method=Image.Quantize.FASTOCTREE).save(buffer, "PNG",
                                                                        optimize=True)
    target.write_bytes(buffer.getvalue())
    return buffer.tell()


def main(argv: list[str]) -> None:
    demo = Path(argv[0] if argv else "out/demo")
    folder = Path(argv[1] if len(argv) > 1 else "docs/img")
    folder.mkdir(parents=True, exist_ok=True)
    for name, (rel, width) in PICTURES.items():
        size = shrink(demo / rel, folder / name, width)
        print(f"{folder / name}: {size / 1000:.0f} KB from {demo / rel}")


if __name__ == "__main__":
    main(sys.argv[1:])
