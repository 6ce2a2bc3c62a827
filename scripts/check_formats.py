#!/usr/bin/env python3
"""Cross-check the mesh files archmesh writes, using independent readers.

Usage: check_formats.py DIR [--expect-cells N] [--expect-area A] [--rtol R]

DIR holds mesh.msh, optionally mesh_binary.msh, mesh.vtu, optionally
boundary.vtu and mesh.vtk, and an OpenFOAM case openfoam/ (constant/polyMesh).
Every file is read with VTK (through pyvista); the cell count and total 2D area
(m^2) must agree across all of them (and with --expect-* when given). The
OpenFOAM mesh is one cell thick: its 2D area is its volume divided by its
z-extent. Prints one line per file and exits 1 on any mismatch or read error.

Needs: pyvista, vtk, numpy.
"""
import argparse
import sys
from pathlib import Path

import numpy as np
import pyvista as pv


# VTK cell types of 2D cells; readers may also emit face zones as line cells.
TWO_D = (pv.CellType.TRIANGLE, pv.CellType.POLYGON, pv.CellType.PIXEL, pv.CellType.QUAD)


def planar_cells(ds):
    """Cell count and total area (m^2) of the 2D cells of `ds`."""
    mask = np.isin(ds.celltypes, TWO_D)
    area, _ = cell_sizes(ds)
    return int(np.count_nonzero(mask)), float(np.sum(area[mask]))


def cell_sizes(ds):
    """Per-cell measure (area for 2D cells, volume for 3D) via VTK."""
    sized = ds.compute_cell_sizes(length=False, area=True, volume=True)
    return sized.cell_data["Area"], sized.cell_data["Volume"]


def as_grid(obj):
    """Flatten readers' MultiBlock output into one dataset."""
    if isinstance(obj, pv.MultiBlock):
        return obj.combine()
    return obj


def read_fluent(path):
    # VTK's reader returns one block per zone, named "NAME:TYPE". Face-zone
    # blocks repeat the cells next to those faces, so keep cell zones only.
    blocks = pv.FluentReader(str(path)).read()
    cells, area = 0, 0.0
    for key in blocks.keys():
        if key.rsplit(":", 1)[-1] in ("fluid", "solid"):
            n, a = planar_cells(as_grid(blocks[key]))
            cells, area = cells + n, area + a
    return cells, area


def read_vtk_file(path):
    return planar_cells(as_grid(pv.read(str(path))))


def read_foam(case_dir):
    marker = case_dir / "case.foam"
    if not marker.exists():
        marker.write_text("")
    reader = pv.POpenFOAMReader(str(marker))
    reader.enable_all_patch_arrays()
    mesh = reader.read()
    internal = mesh["internalMesh"]
    _, vol = cell_sizes(internal)
    zmin, zmax = internal.bounds[4], internal.bounds[5]
    dz = zmax - zmin
    if dz <= 0:
        raise ValueError(f"OpenFOAM mesh has no z-extent (bounds {internal.bounds})")
    patches = []
    if "boundary" in mesh.keys():
        patches = [n for n in mesh["boundary"].keys()]
    return internal.n_cells, float(np.sum(vol)) / dz, patches


def read_boundary(path):
    ds = as_grid(pv.read(str(path)))
    if "patch" not in ds.cell_data:
        raise ValueError("boundary.vtu has no 'patch' cell array")
    sized = ds.compute_cell_sizes(length=True, area=False, volume=False)
    return ds.n_cells, float(np.sum(sized.cell_data["Length"]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", type=Path)
    ap.add_argument("--expect-cells", type=int)
    ap.add_argument("--expect-area", type=float)
    ap.add_argument("--rtol", type=float, default=1e-6)
    args = ap.parse_args()
    d = args.dir
    failures = []
    results = {}

    def attempt(label, fn, *a):
        try:
            results[label] = fn(*a)
        except Exception as e:  # report every reader's failure, not just the first
            failures.append(f"{label}: read failed: {e}")

    attempt("mesh.msh", read_fluent, d / "mesh.msh")
    if (d / "mesh_binary.msh").exists():
        attempt("mesh_binary.msh", read_fluent, d / "mesh_binary.msh")
    attempt("mesh.vtu", read_vtk_file, d / "mesh.vtu")
    if (d / "mesh.vtk").exists():
        attempt("mesh.vtk", read_vtk_file, d / "mesh.vtk")
    attempt("openfoam", read_foam, d / "openfoam")

    ref_cells, ref_area = args.expect_cells, args.expect_area
    for label, res in results.items():
        cells, area = res[0], res[1]
        extra = f" patches={res[2]}" if label == "openfoam" else ""
        print(f"{label:18s} cells={cells:<10d} area={area:.12g} m^2{extra}")
        if ref_cells is None:
            ref_cells, ref_area = cells, area
        if cells != ref_cells:
            failures.append(f"{label}: {cells} cells, expected {ref_cells}")
        if ref_area is not None and not np.isclose(area, ref_area, rtol=args.rtol, atol=0):
            failures.append(f"{label}: area {area!r}, expected {ref_area!r}")

    if (d / "boundary.vtu").exists():
        try:
            n, length = read_boundary(d / "boundary.vtu")
            print(f"{'boundary.vtu':18s} lines={n:<10d} length={length:.12g} m")
        except Exception as e:
            failures.append(f"boundary.vtu: read failed: {e}")

    if failures:
        print("FAILED:")
        for f in failures:
            print("  " + f)
        return 1
    print("OK: all readers agree")
    return 0


if __name__ == "__main__":
    sys.exit(main())
