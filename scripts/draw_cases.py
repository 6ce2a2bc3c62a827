#!/usr/bin/env python3
"""Draw the two archmesh test-case drawings reproducibly.

Outputs (8-bit greyscale PNG, fluid/air = 255 white, solid = 0 black):

* ``cases/reichstag/drawing.png`` -- elevation of the Reichstag building,
  0.1 m per pixel, 1570 x 600 px (157.0 m x 60.0 m).
* ``cases/occupant/drawing.png``  -- seated person in profile inside a room
  section, 0.005 m per pixel, 600 x 520 px (3.0 m x 2.6 m).

Edges are anti-aliased: every pixel's grey level is 255 * (1 - solid
coverage), where coverage is measured by supersampling.  Each pixel is first
sampled on a 4 x 4 grid; pixels that are mixed (and their 8 neighbours) are
then resampled on a 16 x 16 grid, so grey levels resolve 1/256 of a pixel
area.  The mesher recovers the boundary as the 128 isocontour of the bilinear
interpolant.  Axis-aligned edges that lie on pixel boundaries come out as
exact 0/255 steps, so rectangular corners stay crisp.

All geometry is in metres with x to the right and y up, origin at the
bottom-left corner of the image (the ground / floor is the bottom edge).
The dimensions below are mirrored in ``cases/DIMENSIONS.md``.

Only numpy and Pillow are used; the output is deterministic (no randomness,
no PNG metadata).  Usage: ``python3 scripts/draw_cases.py`` from anywhere.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent

COARSE_SS = 4  # samples per pixel axis, first pass
FINE_SS = 16  # samples per pixel axis, boundary pixels

# ---------------------------------------------------------------------------
# Reichstag elevation (metres).  Pixel size 0.1 m.
# ---------------------------------------------------------------------------
R_PX = 0.1  # m per pixel
R_AIR_SIDE = 10.0  # air left and right of the facade
R_FACADE = 137.0  # facade length
R_W = R_AIR_SIDE + R_FACADE + R_AIR_SIDE  # 157.0 m -> 1570 px
R_H = 60.0  # 47.0 m dome top + 13.0 m air above -> 600 px
R_X0 = R_AIR_SIDE  # facade left end, x = 10.0
R_X1 = R_AIR_SIDE + R_FACADE  # facade right end, x = 147.0
R_XC = 0.5 * (R_X0 + R_X1)  # building axis, x = 78.5
R_ROOF = 23.5  # main roof / cornice height
R_TOWER_W = 20.0  # corner tower width (towers flush with the facade ends)
R_TOWER_H = 28.0  # corner tower height
R_PORTICO_HALF = 24.0  # central portico half-width (48 m wide)
R_PORTICO_H = 26.5  # portico entablature top
R_PEDIMENT_APEX = 32.5  # pediment apex height (6 m high triangle)
R_DOME_HALF = 20.0  # dome half-width (40 m wide)
R_DOME_BASE = R_ROOF  # dome springs from the main roof level
R_DOME_H = 23.5  # dome rise -> top at 47.0 m


def reichstag_inside(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """True where (x, y) [m] is solid in the Reichstag elevation."""

    def rect(x0, y0, x1, y1):
        return (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)

    solid = rect(R_X0, 0.0, R_X1, R_ROOF)
    solid |= rect(R_X0, 0.0, R_X0 + R_TOWER_W, R_TOWER_H)
    solid |= rect(R_X1 - R_TOWER_W, 0.0, R_X1, R_TOWER_H)
    solid |= rect(R_XC - R_PORTICO_HALF, 0.0, R_XC + R_PORTICO_HALF, R_PORTICO_H)
    # Pediment: isosceles triangle on top of the portico.
    slope = (R_PEDIMENT_APEX - R_PORTICO_H) / R_PORTICO_HALF
    ped_top = R_PEDIMENT_APEX - slope * np.abs(x - R_XC)
    solid |= (y >= R_PORTICO_H) & (y <= ped_top)
    # Dome: upper half of an ellipse standing on the roof.
    u = (x - R_XC) / R_DOME_HALF
    v = (y - R_DOME_BASE) / R_DOME_H
    solid |= (y >= R_DOME_BASE) & (u * u + v * v <= 1.0)
    return solid


# ---------------------------------------------------------------------------
# Seated occupant in a room section (metres).  Pixel size 0.005 m.
# Person faces +x.  Shapes are signed-distance primitives joined by a
# polynomial smooth-min (fillet size OCC_BLEND) so the joints have no creases.
# ---------------------------------------------------------------------------
O_PX = 0.005  # m per pixel
O_W = 3.0  # room width  -> 600 px
O_H = 2.6  # room height -> 520 px (floor = bottom edge, ceiling = top edge)
OCC_BLEND = 0.04  # smooth-union blend width [m]

# Each entry: (name, kind, parameters).  Capsules: end points a, b and
# radius r.  Ellipses: centre and semi-axes.  Rounded boxes: x0, y0, x1, y1,
# corner radius.  Parts that stand on the floor extend below y = 0 so they
# meet the floor at a right angle (no tangential contact slits).
OCC_PARTS = [
    # seat block (stool) the person sits on, part of the same solid
    ("seat", "rbox", (1.16, -0.10, 1.44, 0.46, 0.03)),
    # pelvis / buttocks
    ("buttocks", "ellipse", (1.22, 0.56, 0.14, 0.11)),
    # thigh, horizontal lap (0.17 m thick, top of lap at 0.605 m)
    ("thigh", "capsule", (1.24, 0.52, 1.70, 0.52, 0.085)),
    # lower leg from knee to ankle (0.13 m thick)
    ("shin", "capsule", (1.70, 0.50, 1.67, 0.10, 0.065)),
    # foot flat on the floor, toes forward (0.25 m long, 0.09 m high)
    ("foot", "rbox", (1.60, -0.10, 1.88, 0.09, 0.035)),
    # torso, slightly reclined (0.26 m deep)
    ("torso", "capsule", (1.22, 0.62, 1.19, 0.96, 0.13)),
    # chest / belly front
    ("chest", "ellipse", (1.25, 0.84, 0.12, 0.16)),
    # neck (0.11 m thick)
    ("neck", "capsule", (1.20, 1.02, 1.22, 1.13, 0.055)),
    # head: ellipse 0.19 m x 0.23 m, top at 1.315 m
    ("head", "ellipse", (1.235, 1.20, 0.095, 0.115)),
    # upper arm hanging along the side (0.10 m thick)
    ("upper_arm", "capsule", (1.19, 1.00, 1.30, 0.67, 0.05)),
    # forearm resting on the lap (0.09 m thick, overlaps the thigh)
    ("forearm", "capsule", (1.30, 0.65, 1.60, 0.63, 0.045)),
    # hand on the knee (0.13 m x 0.08 m)
    ("hand", "ellipse", (1.645, 0.62, 0.065, 0.04)),
]


def sd_capsule(x, y, ax, ay, bx, by, r):
    px, py = x - ax, y - ay
    dx, dy = bx - ax, by - ay
    h = np.clip((px * dx + py * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    return np.hypot(px - h * dx, py - h * dy) - r


def sd_ellipse(x, y, cx, cy, rx, ry):
    # Approximate distance (exact sign): k0 (k0 - 1) / k1.
    px, py = x - cx, y - cy
    k0 = np.hypot(px / rx, py / ry)
    k1 = np.hypot(px / (rx * rx), py / (ry * ry))
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def sd_rbox(x, y, x0, y0, x1, y1, r):
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    qx = np.abs(x - cx) - (0.5 * (x1 - x0) - r)
    qy = np.abs(y - cy) - (0.5 * (y1 - y0) - r)
    outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
    return outside + np.minimum(np.maximum(qx, qy), 0.0) - r


def smin(a, b, k):
    h = np.maximum(k - np.abs(a - b), 0.0) / k
    return np.minimum(a, b) - h * h * k * 0.25


SDF = {"capsule": sd_capsule, "ellipse": sd_ellipse, "rbox": sd_rbox}


def occupant_sdf(x, y):
    d = None
    for _name, kind, params in OCC_PARTS:
        di = SDF[kind](x, y, *params)
        d = di if d is None else smin(d, di, OCC_BLEND)
    return d


def occupant_inside(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """True where (x, y) [m] is solid (the person and the seat)."""
    return occupant_sdf(x, y) <= 0.0


# ---------------------------------------------------------------------------
# Rasteriser
# ---------------------------------------------------------------------------
def coverage(inside, rows, cols, px, height_m, ss):
    """Solid coverage of the pixels (rows[i], cols[i]) with ss x ss samples."""
    off = (np.arange(ss) + 0.5) / ss
    ox, oy = np.meshgrid(off, off)  # sub-pixel offsets, oy downward
    ox, oy = ox.ravel(), oy.ravel()
    out = np.empty(rows.size)
    chunk = max(1, 4_000_000 // (ss * ss))
    for s in range(0, rows.size, chunk):
        r = rows[s : s + chunk, None].astype(np.float64)
        c = cols[s : s + chunk, None].astype(np.float64)
        x = (c + ox[None, :]) * px
        y = height_m - (r + oy[None, :]) * px
        out[s : s + chunk] = inside(x, y).mean(axis=1)
    return out


def render(inside, w_px, h_px, px):
    height_m = h_px * px
    rr, cc = np.mgrid[0:h_px, 0:w_px]
    cov = coverage(inside, rr.ravel(), cc.ravel(), px, height_m, COARSE_SS)
    cov = cov.reshape(h_px, w_px)
    mixed = (cov > 0.0) & (cov < 1.0)
    # Dilate by one pixel so thin boundary crossings missed by the coarse
    # grid in one pixel are still caught in the fine pass.
    band = mixed.copy()
    band[1:, :] |= mixed[:-1, :]
    band[:-1, :] |= mixed[1:, :]
    band[:, 1:] |= band[:, :-1].copy()
    band[:, :-1] |= band[:, 1:].copy()
    br, bc = np.nonzero(band)
    cov[br, bc] = coverage(inside, br, bc, px, height_m, FINE_SS)
    grey = np.rint(255.0 * (1.0 - cov)).astype(np.uint8)
    return grey


def save(grey: np.ndarray, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    # No pnginfo -> no text/time chunks; output is byte-reproducible.
    Image.fromarray(grey, mode="L").save(path, format="PNG", optimize=False, compress_level=9)
    print(f"wrote {path.relative_to(ROOT)}  {grey.shape[1]} x {grey.shape[0]} px")


def main() -> None:
    rw, rh = round(R_W / R_PX), round(R_H / R_PX)
    save(render(reichstag_inside, rw, rh, R_PX), ROOT / "cases/reichstag/drawing.png")
    ow, oh = round(O_W / O_PX), round(O_H / O_PX)
    save(render(occupant_inside, ow, oh, O_PX), ROOT / "cases/occupant/drawing.png")


if __name__ == "__main__":
    main()
