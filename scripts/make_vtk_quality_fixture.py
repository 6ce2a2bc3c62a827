#!/usr/bin/env python3
"""Write tests/data/vtk_quad_quality.json: VTK's own quad quality numbers.

For ~200 random convex quads (fixed seed) plus a handful of named special
cases (ideal shapes, a concave quad, a clockwise quad, a collapsed quad, a
zero-length edge, tiny and far-from-origin quads), this computes VTK's
max_edge_ratio, skew, scaled_jacobian and condition with pyvista's
cell_quality (vtkCellQuality / vtkMeshQuality, i.e. Verdict), and
cross-checks them against vtkMeshQuality's static quad functions.

tests/quality.rs reads the JSON and asserts that archmesh's Verdict metrics
agree to 1e-9, so the Rust test suite does not need Python.

Usage: python scripts/make_vtk_quality_fixture.py [out.json]
"""
import json
import math
import struct
import sys
from pathlib import Path

import numpy as np
import pyvista as pv
import vtk

MEASURES = ["max_edge_ratio", "skew", "scaled_jacobian", "condition"]
SEED = 20240607
N_RANDOM = 200


def cell_quality(mesh, measures):
    """pyvista >= 0.45 has cell_quality; older versions compute_cell_quality."""
    if hasattr(mesh, "cell_quality"):
        out = mesh.cell_quality(measures)
        return {m: np.asarray(out.cell_data[m], dtype=float) for m in measures}
    res = {}
    for m in measures:
        out = mesh.compute_cell_quality(quality_measure=m)
        res[m] = np.asarray(out.cell_data["CellQuality"], dtype=float)
    return res


def random_convex_quad(rng):
    while True:
        ang = np.sort(rng.uniform(0.0, 2.0 * math.pi, 4))
        rad = rng.uniform(0.3, 1.0, 4)
        p = np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)
        # anisotropic stretch, rotation, scale, translation
        p[:, 0] *= rng.uniform(0.2, 5.0)
        t = rng.uniform(0.0, 2.0 * math.pi)
        rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
        p = p @ rot.T
        p *= 10.0 ** rng.uniform(-3.0, 2.0)
        p += rng.uniform(-100.0, 100.0, 2)
        e = np.roll(p, -1, axis=0) - p
        cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
        if np.all(cross > 0):
            return p


def special_cases():
    s3 = math.sqrt(3.0) / 2.0
    return [
        ("unit_square", [[0, 0], [1, 0], [1, 1], [0, 1]]),
        ("rectangle_2x1", [[0, 0], [2, 0], [2, 1], [0, 1]]),
        ("rhombus_60", [[0, 0], [1, 0], [1.5, s3], [0.5, s3]]),
        ("trapezoid", [[0, 0], [4, 0], [3, 2], [1, 2]]),
        ("concave_dart", [[0, 0], [2, 0], [1, 0.5], [0, 2]]),
        ("clockwise_square", [[0, 0], [0, 1], [1, 1], [1, 0]]),
        ("collapsed_p3_eq_p2", [[0, 0], [1, 0], [0.5, 1], [0.5, 1]]),
        ("zero_edge_p1_eq_p0", [[0, 0], [0, 0], [1, 1], [0, 1]]),
        ("tiny_square", [[0, 0], [1e-9, 0], [1e-9, 1e-9], [0, 1e-9]]),
        ("far_from_origin", [[1e6, 1e6], [1e6 + 0.3, 1e6 + 0.01], [1e6 + 0.31, 1e6 + 0.2], [1e6 - 0.02, 1e6 + 0.25]]),
        ("sliver", [[0, 0], [10, 0], [10, 0.01], [0, 0.01]]),
        ("bowtie", [[0, 0], [1, 1], [1, 0], [0, 1]]),
        # thresholds of VTK's Verdict: relative zero 2.22e-15, absolute centre-normal 4.44e-15
        ("square_3.4e-8", [[0, 0], [3.4e-8, 0], [3.4e-8, 3.4e-8], [0, 3.4e-8]]),
        ("square_3.2e-8", [[0, 0], [3.2e-8, 0], [3.2e-8, 3.2e-8], [0, 3.2e-8]]),
        ("short_edge_1e-14", [[0, 0], [1, 0], [1, 1], [0, 1e-14]]),
        ("short_edge_3.5e-15", [[0, 0], [1, 0], [1, 1], [0, 3.5e-15]]),
        ("short_edge_3e-15", [[0, 0], [1, 0], [1, 1], [0, 3e-15]]),
        ("flat_corner", [[0, 0], [1, 1e-12], [2, 0], [1, 1]]),
        ("collapsed_tiny", [[0, 0], [1e-9, 0], [0.5e-9, 1e-9], [0.5e-9, 1e-9]]),
        ("all_same_point", [[1, 1], [1, 1], [1, 1], [1, 1]]),
        ("clockwise_parallelogram", [[0, 0], [0.3, 1], [1.3, 1], [1, 0]]),
    ]


def build_grid(quads):
    pts = np.zeros((4 * len(quads), 3))
    for i, q in enumerate(quads):
        pts[4 * i : 4 * i + 4, :2] = q
    cells = np.hstack([[4, 4 * i, 4 * i + 1, 4 * i + 2, 4 * i + 3] for i in range(len(quads))])
    types = np.full(len(quads), pv.CellType.QUAD, dtype=np.uint8)
    return pv.UnstructuredGrid(cells, types, pts)


def static_check(grid, values):
    """Cross-check with vtkMeshQuality's static per-cell functions."""
    fns = {
        "max_edge_ratio": vtk.vtkMeshQuality.QuadMaxEdgeRatio,
        "skew": vtk.vtkMeshQuality.QuadSkew,
        "scaled_jacobian": vtk.vtkMeshQuality.QuadScaledJacobian,
        "condition": vtk.vtkMeshQuality.QuadCondition,
    }
    for i in range(grid.n_cells):
        cell = grid.GetCell(i)
        for m, fn in fns.items():
            a, b = fn(cell), values[m][i]
            if not (a == b or abs(a - b) <= 1e-12 * max(1.0, abs(a))):
                raise SystemExit(f"cell {i} {m}: vtkMeshQuality {a} != cell_quality {b}")


def bits(x):
    """IEEE-754 bit pattern as 16 hex digits, so the Rust test reads exact values."""
    return struct.pack(">d", float(x)).hex()


def main():
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent / "tests/data/vtk_quad_quality.json"
    rng = np.random.default_rng(SEED)
    named = special_cases()
    quads = [np.asarray(q, dtype=float) for _, q in named]
    kinds = [k for k, _ in named]
    for _ in range(N_RANDOM):
        quads.append(random_convex_quad(rng))
        kinds.append("random_convex")
    grid = build_grid(quads)
    values = cell_quality(grid, MEASURES)
    static_check(grid, values)
    records = []
    for i, q in enumerate(quads):
        records.append(
            {
                "kind": kinds[i],
                "corners": [[float(x), float(y)] for x, y in q],
                # exact copies: JSON float parsers need not round correctly
                "corners_bits": [[bits(x), bits(y)] for x, y in q],
                **{m: float(values[m][i]) for m in MEASURES},
                **{m + "_bits": bits(values[m][i]) for m in MEASURES},
            }
        )
    doc = {
        "generator": "scripts/make_vtk_quality_fixture.py",
        "seed": SEED,
        "vtk_version": vtk.vtkVersion.GetVTKVersion(),
        "pyvista_version": pv.__version__,
        "measures": MEASURES,
        "quads": records,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    # repr-exact floats: json writes shortest round-trip representations.
    out.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {len(records)} quads to {out}")


if __name__ == "__main__":
    main()
