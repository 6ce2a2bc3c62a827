"""Random skylines meshed at coarse starting cells, judged by checkMesh.

The validation cases are two drawings; a mesher's weak spots show on
others. A building's roof corner that falls two or three pixels into a
starting cell, a street one cell wide, a roof cut by a cell side: each
made meshes that OpenFOAM's checkMesh failed (highly skew faces, aspect
ratios over 1000) while the two cases passed. This draws skylines of 20
buildings from several seeds (scripts/bench.py's generator, whole-metre
sizes on 1 m pixels), meshes each at several starting cell sizes with
the release binary and its boundary layers (the bench's case file), and
requires of every mesh:

  - checkMesh prints "Mesh OK." (OpenFOAM's own judgement of the polyMesh),
  - VTK finds no inverted cell (scaled Jacobian > 0 by vtkMeshQuality),
  - report.json's `solver_checks` predicted checkMesh's figures
    (non-orthogonality, skewness, the faces over its limits; see
    check_openfoam.py), and mesh.vtu's per-cell non-orthogonality and
    skewness are checkMesh's own fields (-writeFields), cell for cell.

A run whose starting grid cannot keep the drawing's topology (a street
narrower than a starting cell is filled; archmesh warns and reports
`stages.level.topology_preserved = false`) has walls that are not all the
drawing's, but its mesh is still a CFD mesh and is judged alike; the table
says which runs those are. At least --min-judged runs must be judged (a
run that exits non-zero is a failure). The outputs of the runs that pass are removed (--keep keeps
them); out/skylines/skylines.json lists every run's figures. Exits
non-zero when a check fails.

    python scripts/skyline_sweep.py --out out/skylines [--seeds 1-8] [--cells 4.0,3.3,2.8,2.4,2.0,1.6,1.3] [--keep]
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyvista as pv

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))
import bench  # noqa: E402  (the skyline generator and its case file)
import check_openfoam  # noqa: E402  (checkMesh's verdict)

BINARY = ROOT / "target" / "release" / "archmesh"
PIXEL = 1.0
BUILDINGS = 20


def seed_range(text: str) -> list[int]:
    """'1-6' or '1,3,5' → seeds."""
    if "-" in text:
        lo, hi = (int(v) for v in text.split("-", 1))
        return list(range(lo, hi + 1))
    return [int(v) for v in text.split(",")]


def write_case(seed: int, cell: float, folder: Path) -> Path:
    """The skyline's image and the bench's case file at this cell size."""
    folder.mkdir(parents=True, exist_ok=True)
    buildings, domain = bench.skyline(seed, BUILDINGS)
    image = folder / "skyline.png"
    bench.draw_skyline(buildings, domain, PIXEL, image)
    case = folder / "case.toml"
    case.write_text(
        bench.SKYLINE_CASE.format(
            seed=seed,
            n=len(buildings),
            image=image.name,
            px=PIXEL,
            cell=cell,
            h1=bench.SKYLINE_FIRST_HEIGHT_PER_CELL * cell,
            layers=bench.SKYLINE_LAYERS,
            growth=bench.SKYLINE_GROWTH,
        )
    )
    return case


def check_mesh_failures(case: Path) -> tuple[bool, list[str], str, dict]:
    """checkMesh's verdict (check_openfoam's), its failed-check lines
    ("***..."), its log and its per-cell fields (-writeFields)."""
    ok, _, text, fields = check_openfoam.check_mesh_with_fields(case)
    return ok, check_openfoam.failed_lines(text), text, fields


def measure(mesh: Path) -> dict:
    """A written mesh's figures: from report.json, VTK's (cells, minimum
    scaled Jacobian) and checkMesh's verdict."""
    report = json.loads((mesh / "report.json").read_text())
    # The first layer is recorded, not judged: a layer compressed to fit a
    # narrow street is archmesh's design, one compressed over an open roof
    # is a defect to see.
    first = report["boundary_layer"]["first_height"]
    grid = pv.read(mesh / "mesh.vtu")
    ok, failed, log, fields = check_mesh_failures(mesh / "openfoam")
    digits = check_openfoam.write_precision(mesh / "openfoam")
    return {
        "topology_preserved": bool(report["stages"]["level"]["topology_preserved"]),
        "first_height_min_share": first["min"] / first["target"],
        "first_height_within_5pct": first["within_5pct"],
        "cells": int(grid.n_cells),
        "min_scaled_jacobian": float(np.min(grid.cell_quality("scaled_jacobian")["scaled_jacobian"])),
        "mesh_ok": ok,
        "failed": failed,
        # report.json's prediction of checkMesh's figures, against them.
        "solver_checks_disagree": check_openfoam.solver_check_problems(report, log, mesh / "openfoam"),
        # mesh.vtu's figures cell by cell, against checkMesh's fields.
        "cell_figures_disagree": check_openfoam.cell_field_problems(mesh / "mesh.vtu", fields, digits),
        "skewness_max": report.get("solver_checks", {}).get("openfoam", {}).get("skewness_max"),
    }


def mesh_problems(row: dict) -> list[str]:
    """What checkMesh and VTK find wrong with a judged run's mesh."""
    problems = []
    if not row["mesh_ok"]:
        problems.append("checkMesh: " + ("; ".join(row["failed"]) or "no 'Mesh OK.'"))
    if row["solver_checks_disagree"]:
        problems.append("report.json's solver_checks against checkMesh: " + "; ".join(row["solver_checks_disagree"]))
    if row["cell_figures_disagree"]:
        problems.append("mesh.vtu's solver figures against checkMesh's fields: " + "; ".join(row["cell_figures_disagree"]))
    if row["min_scaled_jacobian"] <= 0.0:
        problems.append(f"VTK: inverted cell (min scaled Jacobian {row['min_scaled_jacobian']:.3f})")
    return problems


def judge(seed: int, cell: float, out: Path, keep: bool) -> dict:
    run = out / f"s{seed}_{cell}"
    if run.exists():
        shutil.rmtree(run)
    case = write_case(seed, cell, run / "input")
    mesh = run / "mesh"
    cmd = [str(BINARY), "mesh", str(case), "--out", str(mesh), "--quiet", "--formats", "foam,vtu"]
    env = dict(os.environ, RAYON_NUM_THREADS="1")
    done = subprocess.run(cmd, capture_output=True, text=True, env=env)
    row = {"seed": seed, "cell_size": cell}
    if done.returncode != 0:
        return {**row, "error": done.stderr.strip()}
    row.update(measure(mesh))
    if not keep and verdict(row).startswith("ok"):
        # Tens of MB each; the failures stay to be looked at.
        shutil.rmtree(run)
    return row


def verdict(row: dict) -> str:
    if "error" in row:
        return "FAIL: " + row["error"]
    problems = mesh_problems(row)
    if problems:
        return "FAIL: " + " | ".join(problems)
    return "ok" if row["topology_preserved"] else "ok (the starting grid fills a street: warned)"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "skylines")
    parser.add_argument("--seeds", default="1-8", help="seeds, '1-8' or '1,3,5'")
    parser.add_argument("--cells", default="4.0,3.3,2.8,2.4,2.0,1.6,1.3", help="starting cell sizes in metres")
    parser.add_argument("--min-judged", type=int, default=56, help="fewest runs that must be judged")
    parser.add_argument("--keep", action="store_true", help="keep the outputs of the runs that pass")
    args = parser.parse_args()
    if shutil.which("checkMesh") is None:
        print("skyline sweep: checkMesh is not on PATH; source OpenFOAM's etc/bashrc", file=sys.stderr)
        return 2
    jobs = [(s, float(c)) for s in seed_range(args.seeds) for c in args.cells.split(",")]
    args.out.mkdir(parents=True, exist_ok=True)
    with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        rows = list(pool.map(lambda job: judge(*job, args.out, args.keep), jobs))
    print(f"{'seed':>5} {'cell m':>6} {'cells':>8} {'min SJ':>7} {'h1 min':>6}  verdict")
    judged = failed = 0
    for row in rows:
        text = verdict(row)
        judged += "error" not in row
        failed += text.startswith("FAIL")
        cells = row.get("cells", 0)
        sj = row.get("min_scaled_jacobian", float("nan"))
        h1 = row.get("first_height_min_share", float("nan"))
        print(f"{row['seed']:>5} {row['cell_size']:>6} {cells:>8} {sj:>7.3f} {h1:>6.3f}  {text}")
    return finish("skyline sweep", args.out / "skylines.json", rows, judged, failed, args.min_judged)


def finish(name: str, listing: Path, rows: list[dict], judged: int, failed: int, min_judged: int) -> int:
    """Writes every run's row to `listing`, prints the tally, and gives the
    exit status: 1 if a run failed or too few were judged."""
    listing.write_text(json.dumps(rows, indent=1) + "\n")
    print(f"{judged} of {len(rows)} runs judged, {failed} failed")
    if failed:
        return 1
    if judged < min_judged:
        print(f"{name}: only {judged} runs judged, fewer than {min_judged}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
