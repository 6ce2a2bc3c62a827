#!/usr/bin/env python3
"""Show the limit that blocks the occupant's buoyant case, on a mesh archmesh did not make.

Usage: buoyant_limit.py [--iterations N] [--jitter F] [--buoyant-solver PATH]

Builds OpenFOAM's own blockMesh box (3 m x 2.6 m, 37 x 32 cells, the heated
room's size), moves every interior point by a random offset of up to
--jitter (default 0.08) of a cell in x and y (seeded, so the run repeats;
checkMesh still says "Mesh OK"), and runs the same closed room twice with
gravity off, laminar, from a small uniform velocity:
  1. buoyantBoussinesqSimpleFoam with the settings archmesh writes for a
     buoyant case (tests/data/heated_room);
  2. simpleFoam with the same schemes, relaxation and solvers.
  3. with --buoyant-solver, that solver too (buoyantCellSimpleFoam, which
     scripts/build_buoyant_solver.sh builds: the buoyant equations with the
     velocity corrected by cell gradients).
With g = 0 they all solve the same equations. It prints each solver's
continuity error at the end. On OpenFOAM v1912 the buoyant solver diverges
and simpleFoam converges; the buoyant solvers correct the velocity through
fvc::reconstruct of the face fluxes, simpleFoam through the cell gradient.
The unjittered box (--jitter 0) converges with both. buoyantCellSimpleFoam
converges on the jittered box as simpleFoam does.

A diagnostic, not a test: it exits 0 whatever the outcome, 2 when OpenFOAM
is missing. OpenFOAM's environment must be loaded.
"""
import argparse
import random
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BLOCK_MESH = """FoamFile { version 2.0; format ascii; class dictionary; object blockMeshDict; }
convertToMeters 1;
vertices ((0 0 0) (3 0 0) (3 2.6 0) (0 2.6 0) (0 0 0.026) (3 0 0.026) (3 2.6 0.026) (0 2.6 0.026));
blocks (hex (0 1 2 3 4 5 6 7) (37 32 1) simpleGrading (1 1 1));
boundary (
 left { type symmetryPlane; faces ((0 4 7 3)); }
 right { type symmetryPlane; faces ((1 2 6 5)); }
 floor { type wall; faces ((0 1 5 4)); }
 ceiling { type wall; faces ((3 7 6 2)); }
 frontAndBack { type empty; faces ((0 3 2 1) (4 5 6 7)); }
);
"""


def run(cmd, case):
    return subprocess.run(cmd + ["-case", str(case)], capture_output=True, text=True)


def jitter_points(case, fraction, box=(3, 2.6), cells=(37, 32), seed=1):
    """Move the interior points of the text polyMesh of a `box` of `cells`
    by up to `fraction` of a cell in x and y, alike in both z layers; the
    frame's points stay. Seeded, so a run repeats."""
    path = case / "constant/polyMesh/points"
    text = path.read_text()
    if re.search(r"format\s+binary;", text):
        sys.exit(f"{path} is binary; write the polyMesh as text")
    start = text.index("\n(\n") + 3
    end = text.rindex("\n)")
    rng = random.Random(seed)
    (w, h), (nx, ny) = box, cells
    dx, dy = w / nx, h / ny
    offsets, lines = {}, []
    for line in text[start:end].split("\n"):
        x, y, z = map(float, line.strip("()").split())
        key = (round(x, 9), round(y, 9))
        if key not in offsets:
            inside = 1e-9 < x < w - 1e-9 and 1e-9 < y < h - 1e-9
            offsets[key] = (rng.uniform(-1, 1) * fraction * dx, rng.uniform(-1, 1) * fraction * dy) if inside else (0.0, 0.0)
        ox, oy = offsets[key]
        lines.append(f"({x + ox!r} {y + oy!r} {z!r})")
    path.write_text(text[:start] + "\n".join(lines) + text[end:])


def seeded_room(case, written, iterations):
    """0/, system/ and constant/ from archmesh's heated room; g = 0, laminar, U = (0.01 0.005 0)."""
    for name in ("0", "system"):
        shutil.copytree(written / name, case / name, dirs_exist_ok=True)
    for name in ("transportProperties", "turbulenceProperties", "g"):
        shutil.copy(written / "constant" / name, case / "constant" / name)
    (case / "system/blockMeshDict").write_text(BLOCK_MESH)
    edit(case / "constant/g", r"\(0 -[\d.e-]+ 0\)", "(0 0 0)")
    edit(case / "constant/turbulenceProperties", r"simulationType\s+RAS;", "simulationType laminar;")
    edit(case / "0/U", r"internalField\s+uniform \(0 0 0\);", "internalField   uniform (0.01 0.005 0);")
    edit(case / "system/controlDict", r"endTime\s+\d+;", f"endTime {iterations};")
    edit(case / "system/controlDict", r"\n\s*yPlus\s*\{[^}]*\}", "")


def edit(path, pattern, replacement):
    text = path.read_text()
    new, n = re.subn(pattern, replacement, text)
    if n == 0:
        sys.exit(f"`{pattern}` not found in {path}")
    path.write_text(new)


def as_simple_foam(case):
    edit(case / "system/controlDict", r"application\s+\w+;", "application     simpleFoam;")
    edit(case / "system/fvSolution", r"\bp_rgh\b", "p")
    edit(case / "0/p", r"type calculated; value uniform 0;", "type zeroGradient;")


def last_continuity(log):
    errors = re.findall(r"sum local = ([^,]+),", log)
    return errors[-1] if errors else "none"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=300)
    ap.add_argument("--jitter", type=float, default=0.08)
    ap.add_argument("--buoyant-solver", help="also run this buoyant solver (buoyantCellSimpleFoam)")
    args = ap.parse_args()
    if shutil.which("blockMesh") is None:
        print("OpenFOAM is not available")
        sys.exit(2)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        archmesh = ROOT / "target/release/archmesh"
        subprocess.run([str(archmesh), "mesh", str(ROOT / "tests/data/heated_room/case.toml"), "--out", str(tmp / "room"), "-q"], check=True)
        base = tmp / "base"
        (base / "constant").mkdir(parents=True)
        seeded_room(base, tmp / "room/openfoam", args.iterations)
        if run(["blockMesh"], base).returncode != 0:
            sys.exit("buoyant_limit: blockMesh failed")
        jitter_points(base, args.jitter)
        check = run(["checkMesh"], base).stdout
        print(f"blockMesh box, interior points jittered by up to {args.jitter} of a cell: "
              f"{'Mesh OK' if 'Mesh OK' in check else 'checkMesh FAILED'}")
        solvers = ["buoyantBoussinesqSimpleFoam", "simpleFoam"]
        if args.buoyant_solver:
            solvers.append(str(Path(args.buoyant_solver).resolve()))
        for solver in solvers:
            case = tmp / Path(solver).name
            shutil.copytree(base, case)
            if solver == "simpleFoam":
                as_simple_foam(case)
            res = run([solver], case)
            log = res.stdout + res.stderr
            iterations = len(re.findall(r"^Time = ", log, re.M))
            print(f"{Path(solver).name}: exit {res.returncode}, {iterations} of {args.iterations} iterations, "
                  f"last continuity error (sum local) {last_continuity(log)}")


if __name__ == "__main__":
    main()
