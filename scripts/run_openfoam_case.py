#!/usr/bin/env python3
"""Run the OpenFOAM case archmesh wrote with --openfoam-case, and prove it ran.

Usage: run_openfoam_case.py DIR [--min-iterations N] [--max-speed-ratio R]
                             [--max-speed U] [--json FILE]
                             [--buoyant-solver PATH]

Runs the solver named in DIR/openfoam/system/controlDict (`application`) in
a scratch copy of the case; with --buoyant-solver, a case written for
buoyantBoussinesqSimpleFoam is run with that solver instead (the
cell-gradient one that scripts/build_buoyant_solver.sh builds, which reads
the same files: OpenFOAM v1912's own diverges on distorted meshes, see
scripts/buoyant_limit.py). Then it checks:
  1. the solver exits 0 and ran every iteration up to endTime, and at least
     --min-iterations (default 200);
  2. the last initial residuals are finite and below 1 (no divergence);
  3. the final velocity field, read back with VTK's OpenFOAM reader, stays
     below --max-speed-ratio (default 5) times the inlet speed in the case,
     and below --max-speed (m/s) when given (a closed room has no inlet);
  4. the yPlus function object wrote the wall y+ for every wall patch;
  5. with --min-below-3 PATCH=SHARE, at least SHARE of PATCH's faces have
     y+ below 3 (the occupant's goal, beside the paper's Fig. 10).
It prints the y+ distribution on each wall patch in the paper's bins
(< 30, 30-300, > 300; Fig. 7) and the share below 3 (Fig. 10); --json writes
them, with the wall face centres and their y+, for the validation report.

OpenFOAM's environment must be loaded. Exits 1 on failure, 2 if the solver
is missing.
"""
import argparse
import json
import math
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pyvista as pv


def fail(msg):
    print(f"FAILED: {msg}")
    sys.exit(1)


def control(case, key):
    text = (case / "system/controlDict").read_text()
    m = re.search(rf"^{key}\s+([^;]+);", text, re.M)
    if not m:
        fail(f"{key} missing from controlDict")
    return m.group(1).strip()


def patch_share(text):
    """`PATCH=SHARE` (SHARE in 0..1) as (patch, share), for argparse."""
    patch, sep, share = text.partition("=")
    try:
        value = float(share)
    except ValueError:
        value = math.nan
    if not patch or not sep or not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text!r}: give PATCH=SHARE with SHARE from 0 to 1, e.g. body=0.9")
    return patch, value


def inlet_speed(case):
    """Largest fixedValue velocity on any patch (0 for a closed room)."""
    text = (case / "0/U").read_text()
    speeds = [math.hypot(float(a), float(b)) for a, b in re.findall(r"type fixedValue; value uniform \(([-\d.e]+) ([-\d.e]+) [-\d.e]+\)", text)]
    return max(speeds, default=0.0)


def last_residuals(log):
    """Initial residual of each field at the last iteration."""
    last = log.rsplit("\nTime = ", 1)[-1]
    return {f: float(r) for f, r in re.findall(r"Solving for (\w+), Initial residual = ([^,]+),", last)}


def wall_yplus(case, time):
    """({patch: y+ values}, {patch: face centres}, internal mesh) at `time`."""
    reader = pv.POpenFOAMReader(str(case / "case.foam"))
    reader.enable_all_patch_arrays()
    reader.set_active_time_value(time)
    data = reader.read()
    out, centres = {}, {}
    boundary = data["boundary"]
    for name in boundary.keys():
        block = boundary[name]
        if block is not None and "yPlus" in block.cell_data:
            values = np.asarray(block.cell_data["yPlus"])
            if values.size and np.any(values > 0):
                out[name] = values
                centres[name] = np.asarray(block.cell_centers().points)[:, :2]
    return out, centres, data["internalMesh"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--min-iterations", type=int, default=200)
    ap.add_argument("--max-speed-ratio", type=float, default=5.0)
    ap.add_argument("--max-speed", type=float, help="bound on max |U|, m/s")
    ap.add_argument("--json", help="write iterations, residuals and wall y+ here")
    ap.add_argument("--buoyant-solver", help="run a buoyantBoussinesqSimpleFoam case with this solver")
    ap.add_argument("--min-below-3", metavar="PATCH=SHARE", type=patch_share,
                    help="least share of PATCH's faces with y+ below 3")
    args = ap.parse_args()
    src = Path(args.dir) / "openfoam"
    if not (src / "0").is_dir():
        fail(f"{src} has no 0/ directory; mesh with --openfoam-case")
    application = control(src, "application")
    solver = application
    if args.buoyant_solver and application == "buoyantBoussinesqSimpleFoam":
        solver = str(Path(args.buoyant_solver).resolve())
    if shutil.which(solver) is None:
        print(f"solver {solver} not found")
        sys.exit(2)
    end = int(control(src, "endTime"))
    with tempfile.TemporaryDirectory() as tmp:
        case = Path(tmp) / "case"
        shutil.copytree(src, case)
        res = subprocess.run([solver, "-case", str(case)], capture_output=True, text=True)
        log = res.stdout + res.stderr
        solver_name = Path(solver).name
        (Path(args.dir) / f"log.{solver_name}").write_text(log)
        iterations = len(re.findall(r"^Time = ", log, re.M))
        print(f"{solver_name} (case written for {application}): exit {res.returncode}, {iterations} of {end} iterations")
        if res.returncode != 0:
            fail(f"{solver_name} exited {res.returncode} after {iterations} iterations (log in {args.dir}/log.{solver_name})")
        if iterations < max(end, args.min_iterations):
            fail(f"{iterations} iterations, expected {max(end, args.min_iterations)}")
        residuals = last_residuals(log)
        print("last initial residuals: " + ", ".join(f"{k} {v:.2e}" for k, v in residuals.items()))
        if not residuals or any(not math.isfinite(v) or v >= 1.0 for v in residuals.values()):
            fail(f"diverged: {residuals}")
        yplus, centres, internal = wall_yplus(case, float(end))
        speed = float(np.max(np.linalg.norm(internal.cell_data["U"], axis=1)))
        inlet = inlet_speed(src)
        print(f"max |U| {speed:.3f} m/s (inlet {inlet:.3f} m/s)")
        if not math.isfinite(speed) or (inlet > 0 and speed > args.max_speed_ratio * inlet):
            fail(f"max |U| {speed} m/s against an inlet of {inlet} m/s")
        if args.max_speed is not None and speed > args.max_speed:
            fail(f"max |U| {speed} m/s above --max-speed {args.max_speed} m/s")
        walls = re.findall(r"^\s*(\w[\w.-]*)\s*\{\s*type\s+wall;", (case / "constant/polyMesh/boundary").read_text(), re.M)
        missing = [w for w in walls if w not in yplus]
        if missing:
            fail(f"no yPlus on wall patches {missing}")
        summary = {"solver": solver_name, "application": application, "iterations": iterations, "residuals": residuals, "max_speed": speed, "inlet_speed": inlet, "walls": {}}
        for name, v in yplus.items():
            n = v.size
            summary["walls"][name] = {
                "faces": int(n), "min": float(v.min()), "mean": float(v.mean()), "max": float(v.max()),
                "below_30": int((v < 30).sum()), "between_30_300": int(((v >= 30) & (v <= 300)).sum()),
                "above_300": int((v > 300).sum()), "below_3": int((v < 3).sum()),
                "x": centres[name][:, 0].tolist(), "y": centres[name][:, 1].tolist(), "yplus": v.tolist(),
            }
            below30, mid, above = (v < 30).sum(), ((v >= 30) & (v <= 300)).sum(), (v > 300).sum()
            print(
                f"y+ on {name}: {n} faces, min {v.min():.2f} mean {v.mean():.2f} max {v.max():.2f}; "
                f"<30 {below30} ({100 * below30 / n:.1f}%), 30-300 {mid} ({100 * mid / n:.1f}%), "
                f">300 {above} ({100 * above / n:.1f}%); <3 {(v < 3).sum()} ({100 * (v < 3).sum() / n:.1f}%)"
            )
        if args.min_below_3:
            patch, share = args.min_below_3
            if patch not in summary["walls"]:
                fail(f"--min-below-3: no wall patch {patch} (walls: {', '.join(summary['walls'])})")
            w = summary["walls"][patch]
            if w["below_3"] < share * w["faces"]:
                fail(f"{patch}: {w['below_3']} of {w['faces']} faces with y+ below 3, fewer than {share:.0%}")
        if args.json:
            Path(args.json).write_text(json.dumps(summary, indent=1))
    print("OK")


if __name__ == "__main__":
    main()
