"""Both cases meshed across a range of starting cell sizes, judged by VTK.

The validation runs mesh each case at one resolution; a mesher's weak
spots (a corner that falls near a cell side, a curved wall whose dual
quads are reflex) show at others. For every case and cell size listed in
cases/resolution_sweep.json this meshes the case with the release binary
(its own boundary layers and extension, VTU only), reads mesh.vtu with
VTK (pyvista) and takes the minimum scaled Jacobian by vtkMeshQuality,
and the cell count, then compares them with the committed figures:

  - cells equal within 2 % (a regression),
  - minimum scaled Jacobian within 0.02 (a regression),
  - no inverted cell (VTK's scaled Jacobian > 0 everywhere).

It prints a table with the sizes below the 0.4 target. --acknowledge
writes the current figures as the new reference. Exits non-zero when a
check fails.

    python scripts/resolution_sweep.py --out out/sweep [--acknowledge]
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyvista as pv

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "cases" / "resolution_sweep.json"
BINARY = ROOT / "target" / "release" / "archmesh"
TARGET = 0.4
CELLS_REL = 0.02
SJ_ABS = 0.02


def mesh_one(case: str, cell_size: float, out: Path) -> dict:
    """Meshes one case at one starting cell size and measures it with VTK."""
    run = out / f"{case}_{cell_size}"
    cmd = [str(BINARY), "mesh", str(ROOT / "cases" / case / "case.toml"),
           "--cell-size", str(cell_size), "--out", str(run), "--quiet",
           "--formats", "vtu"]
    env = dict(os.environ, RAYON_NUM_THREADS="1")
    done = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if done.returncode != 0:
        return {"case": case, "cell_size": cell_size, "error": done.stderr.strip()}
    grid = pv.read(run / "mesh.vtu")
    sj = grid.cell_quality("scaled_jacobian")["scaled_jacobian"]
    report = json.loads((run / "report.json").read_text())
    return {
        "case": case,
        "cell_size": cell_size,
        "cells": int(grid.n_cells),
        "min_scaled_jacobian": float(np.min(sj)),
        "report_min_scaled_jacobian": report["quality_verdict"]["scaled_jacobian"]["min"],
        "variants_not_kept": len(report["stages"]["retries"]),
    }


def compare(result: dict, ref: dict | None) -> list[str]:
    """The failed checks of one run against its reference entry."""
    if "error" in result:
        return [f"failed: {result['error']}"]
    fails = []
    if result["min_scaled_jacobian"] <= 0.0:
        fails.append(f"inverted cell (VTK min scaled Jacobian {result['min_scaled_jacobian']:.4f})")
    if abs(result["min_scaled_jacobian"] - result["report_min_scaled_jacobian"]) > 1e-3:
        fails.append("report.json's min scaled Jacobian differs from VTK's by more than 1e-3")
    if ref is None:
        fails.append("no reference figures (run with --acknowledge)")
        return fails
    if abs(result["cells"] - ref["cells"]) > CELLS_REL * ref["cells"]:
        fails.append(f"cells {result['cells']} against {ref['cells']} ± {CELLS_REL:.0%}")
    if abs(result["min_scaled_jacobian"] - ref["min_scaled_jacobian"]) > SJ_ABS:
        fails.append(
            f"min scaled Jacobian {result['min_scaled_jacobian']:.4f} against "
            f"{ref['min_scaled_jacobian']:.4f} ± {SJ_ABS}")
    return fails


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "sweep")
    parser.add_argument("--acknowledge", action="store_true",
                        help="write the current figures as the reference")
    args = parser.parse_args()
    reference = json.loads(REFERENCE.read_text())
    jobs = [(case, size) for case, sizes in reference["cell_sizes"].items() for size in sizes]
    args.out.mkdir(parents=True, exist_ok=True)
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda job: mesh_one(*job, args.out), jobs))
    figures = reference.get("figures", {})
    failed = 0
    print(f"{'case':<10} {'cell m':>7} {'cells':>8} {'min SJ':>7} {'ref':>7}  result")
    for r in results:
        key = f"{r['case']}@{r['cell_size']}"
        ref = figures.get(key)
        fails = [] if args.acknowledge and "error" not in r else compare(r, ref)
        failed += bool(fails)
        sj = r.get("min_scaled_jacobian", float("nan"))
        mark = "" if sj >= TARGET else f"  (below the {TARGET} target)"
        ref_sj = f"{ref['min_scaled_jacobian']:.3f}" if ref else "—"
        print(f"{r['case']:<10} {r['cell_size']:>7} {r.get('cells', 0):>8} {sj:>7.3f} {ref_sj:>7}  "
              + ("; ".join(fails) if fails else "pass") + mark)
    ok = [r for r in results if "error" not in r]
    below = sum(r["min_scaled_jacobian"] < TARGET for r in ok)
    worst = min((r["min_scaled_jacobian"] for r in ok), default=float("nan"))
    print(f"{len(results)} runs; worst min scaled Jacobian {worst:.3f}; "
          f"{below} below the {TARGET} target")
    if args.acknowledge:
        reference["figures"] = {
            f"{r['case']}@{r['cell_size']}": {
                "cells": r["cells"], "min_scaled_jacobian": r["min_scaled_jacobian"]}
            for r in ok}
        REFERENCE.write_text(json.dumps(reference, indent=2) + "\n")
        print(f"wrote {REFERENCE}")
        return 1 if len(ok) < len(results) else 0
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
