#!/usr/bin/env python3
"""Check the buoyant solvers against de Vahl Davis's heated cavity.

Usage: buoyant_cavity.py --solver PATH [--out DIR] [--jitter F]

Meshes tests/data/heated_cavity (a square, left wall 310 K, right wall
300 K, top and bottom adiabatic, Ra = 1e5, Pr = 0.71) with the release
archmesh and its OpenFOAM case, made laminar, and solves it:
  1. on OpenFOAM's own blockMesh grid of the square (99 x 99 cells, the
     case's fields and settings) with buoyantBoussinesqSimpleFoam, and
  2. on that grid with the cell-gradient solver (--solver;
     scripts/build_buoyant_solver.sh builds it);
  3. with the cell-gradient solver on archmesh's mesh, and
  4. on a copy of it whose interior points are moved by up to --jitter
     (default 0.08) of a cell (seeded; checkMesh must still say "Mesh OK"),
     the distortion on which OpenFOAM v1912's buoyant solvers diverge
     (scripts/buoyant_limit.py);
  5. with buoyantBoussinesqSimpleFoam on archmesh's mesh, reported only
     (it diverges there too).
For each run it takes the mean Nusselt number on the hot wall from the
wall's first cells, Nu = L/ΔT · mean((T_wall - T_cell)/d), weighted by face
area. Runs 1-4 must be within 5 % of de Vahl Davis's 4.519 (Int. J. Numer.
Meth. Fluids 3, 1983, the benchmark solution at Ra = 1e5), and runs 1 and 2
within 0.5 % of each other: on a grid where OpenFOAM's own solver
converges, the cell-gradient solver reaches its solution. Writes
DIR/cavity.json. Exits 1 when a check fails, 2 when OpenFOAM is missing.
OpenFOAM's environment must be loaded.
"""
import argparse
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyvista as pv

from buoyant_limit import edit, jitter_points
from run_openfoam_case import control, fail

ROOT = Path(__file__).resolve().parent.parent
CASE = ROOT / "tests/data/heated_cavity/case.toml"
SIDE = 0.04578  # m, the cavity's side (100 px of 4.578e-4 m)
DELTA_T = 10.0  # K
DE_VAHL_DAVIS_NU = 4.519  # mean Nusselt number at Ra = 1e5
TOLERANCE = 0.05
AGREEMENT = 0.005
BLOCK_MESH = """FoamFile { version 2.0; format ascii; class dictionary; object blockMeshDict; }
convertToMeters 1;
vertices ((0 0 0) (L 0 0) (L L 0) (0 L 0) (0 0 T) (L 0 T) (L L T) (0 L T));
blocks (hex (0 1 2 3 4 5 6 7) (99 99 1) simpleGrading (1 1 1));
boundary (\n hot { type wall; faces ((0 4 7 3)); }\n cold { type wall; faces ((1 2 6 5)); }\n bottom { type wall; faces ((0 1 5 4)); }\n top { type wall; faces ((3 7 6 2)); }\n frontAndBack { type empty; faces ((0 3 2 1) (4 5 6 7)); }\n);\n"""


def laminar(case):
    """The written case, laminar and without the yPlus function object."""
    edit(case / "constant/turbulenceProperties", r"simulationType\s+RAS;", "simulationType laminar;")
    edit(case / "system/controlDict", r"\n\s*yPlus\s*\{[^}]*\}", "")


def solve(solver, case):
    """(ran to the end, iterations, the log)."""
    res = subprocess.run([solver, "-case", str(case)], capture_output=True, text=True)
    log = res.stdout + res.stderr
    (case / f"log.{Path(solver).name}").write_text(log)
    iterations = len(re.findall(r"^Time = ", log, re.M))
    end = int(control(case, "endTime"))
    return res.returncode == 0 and iterations == end, iterations, log


def hot_wall_nusselt(case):
    """Mean Nusselt number on the hot wall at the last time written."""
    reader = pv.POpenFOAMReader(str(case / "case.foam"))
    reader.enable_all_patch_arrays()
    reader.set_active_time_value(reader.time_values[-1])
    data = reader.read()
    cells = data["internalMesh"]
    centres = np.asarray(cells.cell_centers().points)[:, :2]
    t_cells = np.asarray(cells.cell_data["T"])
    wall = data["boundary"]["hot"]
    faces = np.asarray(wall.cell_centers().points)[:, :2]
    t_wall = np.asarray(wall.cell_data["T"])
    area = np.asarray(wall.compute_cell_sizes(length=False, volume=False).cell_data["Area"])
    nu = []
    for f, tw in zip(faces, t_wall):
        nearest = np.argmin(np.sum((centres - f) ** 2, axis=1))
        d = centres[nearest, 0] - f[0]  # the hot wall is x = 0
        nu.append((tw - t_cells[nearest]) / d * SIDE / DELTA_T)
    return float(np.sum(np.asarray(nu) * area) / np.sum(area))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--solver", required=True, help="the cell-gradient buoyant solver")
    ap.add_argument("--out", default="out/cavity")
    ap.add_argument("--jitter", type=float, default=0.08)
    args = ap.parse_args()
    if shutil.which("checkMesh") is None:
        print("OpenFOAM is not available")
        sys.exit(2)
    out = Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    archmesh = ROOT / "target/release/archmesh"
    subprocess.run([str(archmesh), "mesh", str(CASE), "--out", str(out / "mesh"), "-q", "--foam-format", "ascii"], check=True)
    base = out / "mesh/openfoam"
    laminar(base)
    jittered = out / "jittered"
    shutil.copytree(base, jittered)
    jitter_points(jittered, args.jitter, box=(SIDE, SIDE), cells=(99, 99))
    check = subprocess.run(["checkMesh", "-case", str(jittered)], capture_output=True, text=True).stdout
    if "Mesh OK" not in check:
        fail(f"checkMesh rejects the jittered cavity (jitter {args.jitter})")
    grid = out / "blockmesh"
    for name in ("0", "system"):
        shutil.copytree(base / name, grid / name)
    (grid / "constant").mkdir()
    for name in ("g", "transportProperties", "turbulenceProperties"):
        shutil.copy(base / "constant" / name, grid / "constant" / name)
    shutil.copy(base / "case.foam", grid / "case.foam")
    (grid / "system/blockMeshDict").write_text(BLOCK_MESH.replace("L", repr(SIDE)).replace("T", "0.001"))
    if subprocess.run(["blockMesh", "-case", str(grid)], capture_output=True).returncode != 0:
        fail("blockMesh failed on the cavity")
    cell = str(Path(args.solver).resolve())
    stock = "buoyantBoussinesqSimpleFoam"
    runs = [
        ("stock_blockmesh", stock, grid, True),
        ("cell_blockmesh", cell, grid, True),
        ("cell_archmesh", cell, base, True),
        ("cell_jittered", cell, jittered, True),
        ("stock_archmesh", stock, base, False),
    ]
    meshes = {grid: "blockMesh grid", base: "archmesh mesh", jittered: "jittered archmesh mesh"}
    results = {}
    for name, solver, src, checked in runs:
        case = out / name
        shutil.copytree(src, case)
        ok, iterations, _ = solve(solver, case)
        nu = hot_wall_nusselt(case) if ok else None
        results[name] = {"solver": Path(solver).name, "mesh": meshes[src], "ran_to_the_end": ok, "iterations": iterations, "nusselt": nu}
        shown = f"Nu {nu:.4f} ({100 * (nu / DE_VAHL_DAVIS_NU - 1):+.1f} % against {DE_VAHL_DAVIS_NU})" if ok else "did not run to the end"
        print(f"{name}: {Path(solver).name} on the {meshes[src]}, {iterations} iterations; {shown}")
        if checked and not ok:
            fail(f"{name}: {Path(solver).name} stopped after {iterations} iterations (log in {case})")
        if checked and abs(nu / DE_VAHL_DAVIS_NU - 1) > TOLERANCE:
            fail(f"{name}: Nu {nu:.3f} is more than {100 * TOLERANCE:.0f} % from de Vahl Davis's {DE_VAHL_DAVIS_NU}")
    theirs, ours = results["stock_blockmesh"]["nusselt"], results["cell_blockmesh"]["nusselt"]
    if abs(ours / theirs - 1) > AGREEMENT:
        fail(f"on the blockMesh grid the cell-gradient solver's Nu {ours:.4f} is more than {100 * AGREEMENT} % from buoyantBoussinesqSimpleFoam's {theirs:.4f}")
    summary = {"reference_nusselt": DE_VAHL_DAVIS_NU, "jitter": args.jitter, "runs": results}
    (out / "cavity.json").write_text(json.dumps(summary, indent=2))
    print("OK")


if __name__ == "__main__":
    main()
