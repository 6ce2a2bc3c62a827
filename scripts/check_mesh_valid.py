#!/usr/bin/env python3
"""Independent check of a mesh.vtu's invariants, with VTK and numpy only.

Usage: check_mesh_valid.py mesh.vtu [--min-scaled-jacobian S]

- every cell is a VTK_QUAD;
- VTK's vtkMeshQuality scaled Jacobian (pyvista cell_quality) is > 0 on every
  cell (none inverted) and its minimum is at least S (default 0.4);
- every edge is used by one or two quads; interior edges by two quads in
  opposite directions (conforming, no hanging nodes);
- the boundary edges form closed loops (one edge in, one out at each point);
- every point is used by some quad.
Exits 1 with a message on the first failed check.
"""
import argparse
import sys
from collections import Counter

import numpy as np
import pyvista as pv


def scaled_jacobian(mesh):
    if hasattr(mesh, "cell_quality"):
        q = mesh.cell_quality(quality_measure="scaled_jacobian")
        return np.asarray(q.cell_data["scaled_jacobian"])
    q = mesh.compute_cell_quality(quality_measure="scaled_jacobian")
    return np.asarray(q.cell_data["CellQuality"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("vtu")
    ap.add_argument("--min-scaled-jacobian", type=float, default=0.4)
    a = ap.parse_args()
    m = pv.read(a.vtu)
    fail = []
    if not np.all(m.celltypes == pv.CellType.QUAD):
        fail.append(f"{np.count_nonzero(m.celltypes != pv.CellType.QUAD)} cells are not quads")
    quads = m.cells.reshape(-1, 5)[:, 1:]
    sj = scaled_jacobian(m)
    if np.any(sj <= 0):
        fail.append(f"{np.count_nonzero(sj <= 0)} inverted cells by VTK's scaled Jacobian")
    if sj.min() < a.min_scaled_jacobian:
        fail.append(f"minimum scaled Jacobian {sj.min():.4f} < {a.min_scaled_jacobian}")
    directed = Counter()
    for q in quads:
        for k in range(4):
            directed[(int(q[k]), int(q[(k + 1) % 4]))] += 1
    if any(c > 1 for c in directed.values()):
        fail.append("an edge is used twice in the same direction")
    out_deg, in_deg = Counter(), Counter()
    boundary = 0
    for (x, y) in directed:
        if (y, x) not in directed:
            boundary += 1
            out_deg[x] += 1
            in_deg[y] += 1
    if any(out_deg[v] != 1 or in_deg[v] != 1 for v in set(out_deg) | set(in_deg)):
        fail.append("the boundary is not made of closed simple loops")
    used = np.zeros(m.n_points, bool)
    used[quads.ravel()] = True
    if not used.all():
        fail.append(f"{np.count_nonzero(~used)} unused points")
    print(f"{a.vtu}: {m.n_cells} quads, {boundary} boundary edges, VTK scaled Jacobian min {sj.min():.4f}")
    for f in fail:
        print("FAIL: " + f)
    sys.exit(1 if fail else 0)


if __name__ == "__main__":
    main()
