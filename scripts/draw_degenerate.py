#!/usr/bin/env python3
"""Draw the degenerate-geometry regression images of tests/degenerate.rs.

Usage: draw_degenerate.py OUT_DIR

Each image is small (about 120 x 80 px, white fluid, black solid) and shows
one way real drawings go wrong. Seeded, so the files are reproducible.
"""
import sys
from pathlib import Path

import numpy as np
from PIL import Image, ImageFilter

W, H = 120, 80


def canvas():
    return np.full((H, W), 255, np.uint8)


def ground_block(a, x0=50, x1=70, top=40):
    a[top:, x0:x1] = 0


def save(a, out, name, fmt="PNG", **kw):
    Image.fromarray(a).save(out / name, fmt, **kw)


def main():
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(7)

    a = canvas()  # a 1-px mast on the ground, a 1-px floating bar
    a[30:, 40] = 0
    a[20, 70:100] = 0
    save(a, out, "one_pixel_lines.png")

    a = canvas()  # two blocks touching at one pixel corner
    a[30:45, 40:55] = 0
    a[45:60, 55:70] = 0
    save(a, out, "pinch.png")

    a = canvas()  # a solid with a fluid hole holding a solid island
    a[20:65, 30:90] = 0
    a[30:55, 45:75] = 255
    a[38:47, 55:65] = 0
    save(a, out, "hole_with_island.png")

    a = canvas()  # a block and single-pixel specks of both colours
    ground_block(a)
    for _ in range(40):
        y, x = rng.integers(2, H - 2), rng.integers(2, W - 2)
        a[y, x] = 255 - a[y, x]
    save(a, out, "specks.png")

    a = canvas()  # a closed courtyard building on the ground
    a[30:, 30:90] = 0
    a[40:70, 45:75] = 255
    save(a, out, "courtyard.png")

    a = canvas()  # solids touching the left side and the top
    a[:, :10] = 0
    a[:15, 60:80] = 0
    ground_block(a, 40, 50, 50)
    save(a, out, "touching_frame.png")

    a = canvas()  # a scanned block: blur, noise and JPEG artefacts
    ground_block(a)
    img = Image.fromarray(a).filter(ImageFilter.GaussianBlur(1.5))
    noisy = np.clip(np.asarray(img, float) + rng.normal(0, 25, (H, W)), 0, 255).astype(np.uint8)
    save(noisy, out, "noisy_scan.jpg", "JPEG", quality=40)

    a = np.full((12, 400), 255, np.uint8)  # a long thin strip with a block
    a[6:, 190:205] = 0
    save(a, out, "extreme_aspect.png")

    # The Reichstag's corner tower, cropped from the case drawing (x 20–40 m,
    # y 0–36 m at 0.1 m per pixel): its top corner lies on the 1 and 2 px
    # grids' vertices.
    case = Path(__file__).resolve().parent.parent / "cases/reichstag/drawing.png"
    reichstag = Image.open(case)
    reichstag.crop((200, reichstag.height - 360, 400, reichstag.height)).save(out / "tower_corner.png")

    # A random skyline (scripts/skyline_sweep.py's seed 160: 20 buildings,
    # 1 m pixels), 714 px wide: on 2.8 px cells a whole number of cells in
    # exact arithmetic, 255.00000000000003 in floating point.
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench  # noqa: E402

    buildings, domain = bench.skyline(160, 20)
    bench.draw_skyline(buildings, domain, 1.0, out / "skyline_714px.png")

    # A random blob (scripts/blob_sweep.py's seed 152: 400 x 500 px of 5 mm)
    # whose two lobes pinch a fluid gap that 12 px starting cells cannot
    # keep: with two layers its mesh has faces checkMesh finds highly skew.
    import blob_sweep  # noqa: E402

    blob_sweep.draw_blob(152, out / "blob_pinch.png")


if __name__ == "__main__":
    main()
