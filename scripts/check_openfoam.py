#!/usr/bin/env python3
"""Prove an archmesh output directory with OpenFOAM's own tools.

Usage: check_openfoam.py DIR

1. checkMesh on DIR/openfoam must print "Mesh OK" and two solution
   directions (1 1 0).
2. fluentMeshToFoam DIR/mesh.msh into a scratch case, then checkMesh there:
   "Mesh OK", the same cell count, and the same patch names and face counts
   as DIR/openfoam (apart from the front/back patch each route names itself).

OpenFOAM's environment must be loaded (source its etc/bashrc). Exits 1 on
any failure; exits 2 if the tools are missing.
"""
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path


def run(cmd):
    res = subprocess.run(cmd, capture_output=True, text=True)
    return res.returncode, res.stdout + res.stderr


def check_mesh(case):
    code, out = run(["checkMesh", "-case", str(case)])
    cells = re.search(r"^\s*cells:\s+(\d+)", out, re.M)
    ok = code == 0 and "Mesh OK." in out
    return ok, int(cells.group(1)) if cells else -1, out


def patches(case):
    """{name: nFaces} from constant/polyMesh/boundary."""
    text = (Path(case) / "constant/polyMesh/boundary").read_text()
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"(\w[\w.-]*)\s*\{[^}]*?nFaces\s+(\d+);", text, re.S)}


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = Path(sys.argv[1])
    if shutil.which("checkMesh") is None or shutil.which("fluentMeshToFoam") is None:
        print("SKIPPED: OpenFOAM tools not found (source OpenFOAM's etc/bashrc)")
        sys.exit(2)
    failures = []
    ok, cells, log = check_mesh(out / "openfoam")
    if not ok:
        failures.append("checkMesh on openfoam/ did not report Mesh OK:\n" + log[-2000:])
    if "Mesh has 2 solution (non-empty) directions (1 1 0)" not in log:
        failures.append("checkMesh did not find a 2D mesh with solution directions (1 1 0)")
    print(f"checkMesh openfoam/: cells={cells} {'Mesh OK' if ok else 'FAILED'}")
    with tempfile.TemporaryDirectory() as scratch:
        shutil.copytree(out / "openfoam" / "system", Path(scratch) / "system")
        code, conv = run(["fluentMeshToFoam", str(out / "mesh.msh"), "-case", scratch])
        if code != 0:
            failures.append("fluentMeshToFoam failed:\n" + conv[-2000:])
        ok2, cells2, log2 = check_mesh(scratch)
        print(f"fluentMeshToFoam + checkMesh: cells={cells2} {'Mesh OK' if ok2 else 'FAILED'}")
        if not ok2:
            failures.append("checkMesh after fluentMeshToFoam did not report Mesh OK:\n" + log2[-2000:])
        if cells2 != cells:
            failures.append(f"cell counts differ: polyMesh {cells}, from mesh.msh {cells2}")
        ours = {k: v for k, v in patches(out / "openfoam").items() if k != "frontAndBack"}
        theirs = {k: v for k, v in patches(scratch).items() if k not in ("frontAndBackPlanes", "defaultFaces")}
        print(f"patches: polyMesh {ours}; from mesh.msh {theirs}")
        if ours != theirs:
            failures.append(f"patches differ: polyMesh {ours} vs fluentMeshToFoam {theirs}")
    for f in failures:
        print("FAIL: " + f)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
