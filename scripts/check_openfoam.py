#!/usr/bin/env python3
"""Prove an archmesh output directory with OpenFOAM's own tools.

Usage: check_openfoam.py DIR

1. checkMesh on DIR/openfoam must print "Mesh OK" and two solution
   directions (1 1 0).
2. The figures checkMesh prints (non-orthogonality max and average, max
   skewness, max aspect ratio, and the counts of faces and cells past its
   limits) must be those archmesh
   predicted in DIR/report.json's `solver_checks`, checkMesh must fail the
   mesh exactly when those figures pass its limits, and Fluent's minimum
   orthogonal quality there can be no better than the cosine of the worst
   non-orthogonality (a cell's quality is at most the cosine of each of its
   internal faces' angles).
3. The same figures cell by cell: checkMesh -writeFields' nonOrthoAngle
   and skewness (run on a scratch copy of the case) must be DIR/mesh.vtu's
   checkmesh_non_orthogonality and checkmesh_skewness, cell for cell.
4. fluentMeshToFoam DIR/mesh.msh into a scratch case, then checkMesh there:
   "Mesh OK", the same cell count, and the same patch names and face counts
   as DIR/openfoam (apart from the front/back patch each route names itself).

OpenFOAM's environment must be loaded (source its etc/bashrc). Exits 1 on
any failure; exits 2 if the tools are missing.
"""
import json
import math
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path


def run(cmd):
    res = subprocess.run(cmd, capture_output=True, text=True)
    return res.returncode, res.stdout + res.stderr


def check_mesh(case, *extra):
    code, out = run(["checkMesh", "-case", str(case), *extra])
    cells = re.search(r"^\s*cells:\s+(\d+)", out, re.M)
    ok = code == 0 and "Mesh OK." in out
    return ok, int(cells.group(1)) if cells else -1, out


# The checks' figures cell by cell: mesh.vtu's array, the checkMesh field
# (-writeFields) of the same figure, and the absolute difference that is
# rounding alone: an angle near 0° is the arc cosine of a cosine within an
# ulp or two of 1 (1e-16 off is 8e-7°), a skewness near 0 the quotient of
# a miss that cancels.
CELL_FIELDS = (
    ("checkmesh_non_orthogonality", "nonOrthoAngle", 1e-5),
    ("checkmesh_skewness", "skewness", 1e-9),
)


def check_mesh_with_fields(case):
    """checkMesh on a scratch copy of `case` with -writeFields for
    CELL_FIELDS: its verdict, cell count and log (as check_mesh's), and
    each field's cell values {name: [float]}."""
    with tempfile.TemporaryDirectory() as scratch:
        copy = Path(scratch) / "case"
        shutil.copytree(Path(case) / "constant" / "polyMesh", copy / "constant" / "polyMesh")
        shutil.copytree(Path(case) / "system", copy / "system")
        wanted = " ".join(field for _, field, _ in CELL_FIELDS)
        ok, cells, log = check_mesh(copy, "-writeFields", f"({wanted})")
        fields = {}
        for _, field, _ in CELL_FIELDS:
            path = copy / "constant" / field
            if path.exists():
                fields[field] = internal_field(path.read_text())
    return ok, cells, log, fields


def internal_field(text: str) -> list[float]:
    """The cell values of an ASCII volScalarField ("internalField
    nonuniform List<scalar> N ( ... )", or "uniform v" with no count)."""
    body = text[text.index("internalField"):]
    uniform = re.match(r"internalField\s+uniform\s+" + NUM, body)
    if uniform:
        return [float(uniform.group(1))]
    m = re.match(r"internalField\s+nonuniform\s+List<scalar>\s*(\d+)\s*\(", body)
    if not m:
        raise ValueError("no internalField list")
    count = int(m.group(1))
    values = body[m.end():body.index(")", m.end())].split()
    if len(values) != count:
        raise ValueError(f"internalField lists {count} values but holds {len(values)}")
    return [float(v) for v in values]


def vtu_cell_arrays(vtu, names):
    """The named cell arrays of a .vtu file, read with VTK's own reader
    (None for a missing one)."""
    from vtk.util.numpy_support import vtk_to_numpy
    import vtk

    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(vtu))
    reader.Update()
    data = reader.GetOutput().GetCellData()
    out = {}
    for name in names:
        array = data.GetArray(name)
        out[name] = None if array is None else vtk_to_numpy(array)
    return out


def cell_field_problems(vtu, fields: dict, digits: int) -> list[str]:
    """Where mesh.vtu's per-cell solver figures differ from checkMesh's
    fields (each compared to REL_TOL, the printed digits, or the rounding
    floor of CELL_FIELDS), with the worst cell of each."""
    try:
        import numpy as np

        ours = vtu_cell_arrays(vtu, [name for name, _, _ in CELL_FIELDS])
    except ImportError as e:
        return [f"the per-cell comparison needs numpy and VTK (scripts/requirements.txt): {e}"]
    problems = []
    for name, field, floor in CELL_FIELDS:
        if ours[name] is None:
            problems.append(f"mesh.vtu has no cell array {name}")
            continue
        if field not in fields:
            problems.append(f"checkMesh wrote no {field} field")
            continue
        a, b = np.asarray(ours[name], float), np.asarray(fields[field], float)
        if len(b) == 1 and len(a) > 1:
            b = np.full_like(a, b[0])
        if a.shape != b.shape:
            problems.append(f"{name}: {len(a)} cells in mesh.vtu, {len(b)} in checkMesh's {field}")
            continue
        printed = np.array([printed_tolerance(v, digits) for v in b])
        tolerance = np.maximum(np.maximum(REL_TOL * np.abs(b), printed), floor)
        within = np.abs(a - b) <= tolerance
        # A NaN on either side is never within.
        bad = int(np.count_nonzero(~within))
        if bad:
            off = np.where(within, -np.inf, np.nan_to_num(np.abs(a - b) - tolerance, nan=np.inf))
            i = int(np.argmax(off))
            problems.append(
                f"{name}: {bad} cells differ from checkMesh's {field}, worst cell {i}: archmesh {a[i]:.12g}, checkMesh {b[i]:.12g}"
            )
    return problems


# A number as checkMesh prints it, ending at its exponent.
NUM = r"(-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)"
# The polyMesh holds archmesh's doubles, and the two computations agree to
# 1e-11 where the centres are taken about each cell (not from absolute
# coordinates, which lose digits far out). checkMesh prints as many
# significant digits as the case's controlDict writes (writePrecision: 12
# for the mesh alone, 8 in a runnable case; trailing zeros dropped, so "4"
# can stand for 4.00000000000), so a figure is compared to half a unit of
# its last significant digit at that precision as well.
REL_TOL = 1e-8
# OpenFOAM's default writePrecision, where the controlDict gives none.
DEFAULT_PRECISION = 6


def write_precision(case) -> int:
    """The case's writePrecision (the significant digits checkMesh prints)."""
    try:
        text = (Path(case) / "system" / "controlDict").read_text()
    except OSError:
        return DEFAULT_PRECISION
    m = re.search(r"^\s*writePrecision\s+(\d+)\s*;", text, re.M)
    return int(m.group(1)) if m else DEFAULT_PRECISION


def printed_tolerance(value: float, precision: int) -> float:
    """Half a unit of the last of `precision` significant digits of `value`
    (2.1426706 at 8 digits: 5e-8)."""
    if value == 0.0 or not math.isfinite(value):
        return 1e-12
    return 0.5 * 10.0 ** (math.floor(math.log10(abs(value))) - precision + 1)


def failed_lines(log: str) -> list[str]:
    """checkMesh's failed-check lines ("***...")."""
    return [line.strip() for line in log.splitlines() if line.strip().startswith("***")]


def checkmesh_figures(log: str) -> dict:
    """The solver figures of a checkMesh log (a missing line is left out)."""
    figures = {}
    m = re.search(r"Mesh non-orthogonality Max: " + NUM + r" average: " + NUM, log)
    if m:
        figures["non_orthogonality_max_deg"] = float(m.group(1))
        figures["non_orthogonality_avg_deg"] = float(m.group(2))
    m = re.search(r"Max skewness = " + NUM, log)
    if m:
        figures["skewness_max"] = float(m.group(1))
    m = re.search(r"Max aspect ratio = " + NUM, log) or re.search(r"Max aspect ratio: " + NUM, log)
    if m:
        figures["aspect_ratio_max"] = float(m.group(1))
    m = re.search(r"High aspect ratio cells found, Max aspect ratio: " + NUM + r", number of cells (\d+)", log)
    figures["high_aspect_ratio_cells"] = int(m.group(2)) if m else 0
    m = re.search(r"Max skewness = " + NUM + r", (\d+) highly skew faces", log)
    figures["highly_skew_faces"] = int(m.group(2)) if m else 0
    m = re.search(r"Number of severely non-orthogonal \(> 70 degrees\) faces: (\d+)", log)
    figures["severely_non_orthogonal_faces"] = int(m.group(1)) if m else 0
    m = re.search(r"Number of non-orthogonality errors: (\d+)", log)
    figures["non_orthogonality_errors"] = int(m.group(1)) if m else 0
    return figures


def solver_check_problems(report: dict, log: str, case=None) -> list[str]:
    """Where report.json's solver_checks disagree with checkMesh's log (of
    the OpenFOAM case `case`, whose controlDict sets the printed digits)."""
    ours = report.get("solver_checks")
    if not ours:
        return ["report.json has no solver_checks"]
    foam = ours["openfoam"]
    theirs = checkmesh_figures(log)
    digits = write_precision(case) if case is not None else DEFAULT_PRECISION
    problems = []
    for key in ("non_orthogonality_max_deg", "non_orthogonality_avg_deg", "skewness_max", "aspect_ratio_max"):
        if key not in theirs:
            # A mesh with no internal face has no non-orthogonality line.
            if not (key.startswith("non_orthogonality") and foam[key] == 0.0):
                problems.append(f"checkMesh printed no {key}")
            continue
        tolerance = max(REL_TOL * abs(theirs[key]), printed_tolerance(theirs[key], digits))
        if abs(foam[key] - theirs[key]) > tolerance:
            problems.append(f"{key}: archmesh {foam[key]:.12g}, checkMesh {theirs[key]:.12g}")
    for key in ("highly_skew_faces", "severely_non_orthogonal_faces", "non_orthogonality_errors", "high_aspect_ratio_cells"):
        if foam[key] != theirs[key]:
            problems.append(f"{key}: archmesh {foam[key]}, checkMesh {theirs[key]}")
    # checkMesh's verdict must be the one archmesh predicted: it fails
    # exactly the meshes with a face or cell past its limits.
    predicted_fail = (
        foam["highly_skew_faces"] > 0 or foam["high_aspect_ratio_cells"] > 0 or foam["non_orthogonality_errors"] > 0
    )
    ok = "Mesh OK." in log
    if predicted_fail == ok:
        failed = failed_lines(log)
        problems.append(
            ("checkMesh says Mesh OK but report.json predicted a failure" if ok else
             "checkMesh fails the mesh on a check report.json does not model or did not predict: " + "; ".join(failed))
        )
    bound = math.cos(math.radians(foam["non_orthogonality_max_deg"]))
    if ours["fluent"]["orthogonal_quality_min"] > bound + 1e-9:
        problems.append(
            f"Fluent orthogonal quality {ours['fluent']['orthogonal_quality_min']:.6f} above "
            f"cos(max non-orthogonality) {bound:.6f}"
        )
    return problems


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
    ok, cells, log, fields = check_mesh_with_fields(out / "openfoam")
    if not ok:
        failures.append("checkMesh on openfoam/ did not report Mesh OK:\n" + log[-2000:])
    if "Mesh has 2 solution (non-empty) directions (1 1 0)" not in log:
        failures.append("checkMesh did not find a 2D mesh with solution directions (1 1 0)")
    print(f"checkMesh openfoam/: cells={cells} {'Mesh OK' if ok else 'FAILED'}")
    report = json.loads((out / "report.json").read_text())
    disagree = solver_check_problems(report, log, out / "openfoam")
    figures = checkmesh_figures(log)
    print(
        "solver checks: checkMesh non-orthogonality max {:.12g} average {:.12g}, max skewness {:.12g}; {}".format(
            figures.get("non_orthogonality_max_deg", float("nan")),
            figures.get("non_orthogonality_avg_deg", float("nan")),
            figures.get("skewness_max", float("nan")),
            "report.json agrees" if not disagree else "report.json DISAGREES",
        )
    )
    failures += ["solver_checks: " + d for d in disagree]
    per_cell = cell_field_problems(out / "mesh.vtu", fields, write_precision(out / "openfoam"))
    print(
        "solver checks cell by cell: mesh.vtu's {} against checkMesh's fields: {}".format(
            ", ".join(name for name, _, _ in CELL_FIELDS), "equal" if not per_cell else "DIFFERENT"
        )
    )
    failures += ["mesh.vtu: " + d for d in per_cell]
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
