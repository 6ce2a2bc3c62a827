#!/usr/bin/env python3
"""Independent check of archmesh's quality numbers.

Usage:
    python scripts/check_quality.py mesh.vtu report.json [--tol-cell 1e-6] [--tol-stats 1e-6]

mesh.vtu must hold the 2D mesh as VTK_QUAD cells (points in the z = 0 plane,
preferably Float64) with these cell-data arrays written by archmesh (in
single precision: tol_cell, 1e-6 by default, is far above a single's
rounding, 6e-8):

    aspect_ratio, skew_angle, scaled_jacobian, condition_number     (paper metrics)
    verdict_max_edge_ratio, verdict_skew,
    verdict_scaled_jacobian, verdict_condition                      (Verdict/VTK metrics)

report.json must hold

    quality.{aspect_ratio,skew_angle,scaled_jacobian,condition_number}.{avg,std,max,min}
    quality_verdict.{max_edge_ratio,skew,scaled_jacobian,condition}.{avg,std,max,min}

Checks:
 (a) VTK's own cell quality (pyvista cell_quality, or compute_cell_quality on
     older pyvista) for max_edge_ratio, skew, scaled_jacobian and condition
     agrees per cell with the verdict_* arrays (|diff| <= tol_cell * max(1, |vtk|)),
     and report.json quality_verdict.scaled_jacobian.min agrees with VTK's
     minimum within 1e-3; the other quality_verdict stats are checked against
     VTK's arrays within tol_stats (relative).
 (b) The paper metrics are recomputed here with numpy from the points and the
     connectivity alone; they must agree per cell with the arrays and, as
     statistics (avg, population std, max, min), with report.json quality.*
     within tol_stats (relative).
 (c) Fluent's orthogonal quality (its manual: per cell, the smallest cosine
     between each face's outward normal and the vectors from the cell's
     centroid to the face's centroid and to the neighbour's centroid) is
     recomputed with numpy, the neighbours found from the connectivity; it
     must be mesh.vtu's fluent_orthogonal_quality cell for cell (tol_cell),
     and its min and avg report.json solver_checks.fluent's within tol_stats.
 (d) checkMesh's aspect ratio of a 2D cell (the larger over the smaller of
     the summed |dy| and |dx| round the quad) is recomputed with numpy; it
     must be mesh.vtu's checkmesh_aspect_ratio cell for cell (tol_cell),
     and its max report.json solver_checks.openfoam.aspect_ratio_max.

Exit status 0 if everything agrees, 1 on a mismatch (each one is listed),
2 on unusable input.
"""
import argparse
import json
import sys

import numpy as np

PAPER = ["aspect_ratio", "skew_angle", "scaled_jacobian", "condition_number"]
VERDICT = {  # VTK measure -> (vtu array, report.json key)
    "max_edge_ratio": ("verdict_max_edge_ratio", "max_edge_ratio"),
    "skew": ("verdict_skew", "skew"),
    "scaled_jacobian": ("verdict_scaled_jacobian", "scaled_jacobian"),
    "condition": ("verdict_condition", "condition"),
}
METRIC_MAX = 1.0e30  # Verdict's VERDICT_DBL_MAX, archmesh's "infinite"
TINY = 1.0e-30  # archmesh's underflow guard of the paper metrics
VTK_QUAD = 9


class Failures:
    def __init__(self):
        self.items = []

    def add(self, msg):
        self.items.append(msg)
        print("MISMATCH: " + msg)


def die(msg):
    print("error: " + msg, file=sys.stderr)
    sys.exit(2)


def vtk_quality(mesh, measures):
    """VTK's cell quality; pyvista >= 0.45 calls it cell_quality, older compute_cell_quality."""
    if hasattr(mesh, "cell_quality"):
        out = mesh.cell_quality(list(measures))
        return {m: np.asarray(out.cell_data[m], dtype=float) for m in measures}
    res = {}
    for m in measures:
        out = mesh.compute_cell_quality(quality_measure=m)
        res[m] = np.asarray(out.cell_data["CellQuality"], dtype=float)
    return res


def quad_corners(mesh):
    types = np.asarray(mesh.celltypes)
    if types.size == 0:
        die("the mesh has no cells")
    if np.any(types != VTK_QUAD):
        bad = sorted(set(int(t) for t in types[types != VTK_QUAD]))
        die(f"only VTK_QUAD (9) cells are supported; found cell types {bad}")
    conn = np.asarray(mesh.cell_connectivity).reshape(-1, 4)
    pts = np.asarray(mesh.points, dtype=float)
    if np.any(np.abs(pts[:, 2]) > 0):
        print("warning: points are not in the z = 0 plane; z is ignored by the paper metrics")
    return pts[conn][:, :, :2]  # (n, 4, 2)


def cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def paper_metrics(p):
    """The paper's metrics (archmesh's definitions), vectorised over quads p (n,4,2)."""
    x1 = p[:, 1] + p[:, 2] - p[:, 0] - p[:, 3]
    x2 = p[:, 2] + p[:, 3] - p[:, 0] - p[:, 1]
    l1 = np.linalg.norm(x1, axis=1)
    l2 = np.linalg.norm(x2, axis=1)
    ok = (l1 >= TINY) & (l2 >= TINY)
    with np.errstate(divide="ignore", invalid="ignore"):
        ar = np.where(ok, np.minimum(l1, l2) / np.maximum(l1, l2), 0.0)
        cosang = np.clip(np.sum(x1 * x2, axis=1) / (l1 * l2), -1.0, 1.0)
        skew_angle = np.where(ok, np.degrees(np.arccos(cosang)), 90.0)
        e = np.roll(p, -1, axis=1) - p  # e_k = P_{k+1} - P_k
        e_prev = np.roll(e, 1, axis=1)  # e_{k-1}
        c = cross(e_prev, e)  # corner k: a x b with a = e_k, b = -e_{k-1}
        le = np.linalg.norm(e, axis=2)
        lp = np.roll(le, 1, axis=1)
        good = (le >= TINY) & (lp >= TINY)
        sines = np.where(good, c / (le * lp), 0.0)
        kappa = np.where(sines >= TINY, 1.0 / sines, METRIC_MAX)
    sj = sines.min(axis=1)
    cond = np.minimum(np.maximum(kappa.max(axis=1), 1.0), METRIC_MAX)
    return {
        "aspect_ratio": ar,
        "skew_angle": skew_angle,
        "scaled_jacobian": sj,
        "condition_number": cond,
    }


def orthogonal_quality(p):
    """Fluent's orthogonal quality of quads p (n,4,2), counter-clockwise."""
    n = p.shape[0]
    # Area centroids, taken about the mean corner (digits survive far out).
    mean = p.mean(axis=1, keepdims=True)
    q = p - mean
    a, b = q, np.roll(q, -1, axis=1)
    c = cross(a, b)
    centroid = mean[:, 0] + np.sum((a + b) * c[..., None], axis=1) / (3.0 * c.sum(axis=1))[:, None]
    start, end = p, np.roll(p, -1, axis=1)  # edge k: corner k -> k+1
    edge = end - start
    normal = np.stack([edge[..., 1], -edge[..., 0]], axis=-1)  # outward (right-hand)
    mid = 0.5 * (start + end)

    def cosine(u, v):
        return np.sum(u * v, axis=-1) / (np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1))

    worst = cosine(normal, mid - centroid[:, None, :]).min(axis=1)
    # Neighbours: the same edge, reversed, in another quad.
    keys = {}
    conn = p  # coordinates identify points exactly (archmesh shares them)
    for cell in range(n):
        for k in range(4):
            keys[(tuple(conn[cell, k]), tuple(conn[cell, (k + 1) % 4]))] = (cell, k)
    for (s0, s1), (cell, k) in keys.items():
        other = keys.get((s1, s0))
        if other is None:
            continue
        d = centroid[other[0]] - centroid[cell]
        worst[cell] = min(worst[cell], float(cosine(normal[cell, k], d)))
    return worst


def stats(x):
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return {"avg": 0.0, "std": 0.0, "max": 0.0, "min": 0.0}
    return {"avg": float(x.mean()), "std": float(x.std()), "max": float(x.max()), "min": float(x.min())}


def rel_ok(got, want, tol):
    return abs(got - want) <= tol * max(abs(want), 1e-6) + 1e-12


def find_section(report, key):
    if key in report:
        return report[key]
    for v in report.values():  # tolerate one level of nesting
        if isinstance(v, dict) and key in v:
            return v[key]
    die(f"report.json has no '{key}' section")


def compare_cells(fail, label, ours, ref, tol):
    ours = np.asarray(ours, dtype=float)
    ref = np.asarray(ref, dtype=float)
    if ours.shape != ref.shape:
        fail.add(f"{label}: {ours.size} values, expected {ref.size}")
        return 0.0
    diff = np.abs(ours - ref)
    allowed = tol * np.maximum(1.0, np.abs(ref))
    bad = np.flatnonzero(~(diff <= allowed))
    worst = float(np.max(diff / np.maximum(1.0, np.abs(ref)))) if diff.size else 0.0
    if bad.size:
        i = int(bad[np.argmax(diff[bad])])
        fail.add(f"{label}: {bad.size} cells differ; worst cell {i}: archmesh {float(ours[i])!r}, reference {float(ref[i])!r}")
    return worst


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("vtu")
    ap.add_argument("report")
    ap.add_argument("--tol-cell", type=float, default=1e-6, help="per-cell tolerance (default 1e-6)")
    ap.add_argument("--tol-stats", type=float, default=1e-6, help="relative tolerance of statistics (default 1e-6)")
    args = ap.parse_args()

    try:
        import pyvista as pv
    except ImportError:
        die("pyvista is required (pip install pyvista)")
    mesh = pv.read(args.vtu)
    if not isinstance(mesh, pv.UnstructuredGrid):
        mesh = mesh.cast_to_unstructured_grid()
    with open(args.report) as f:
        report = json.load(f)
    missing = [a for a in PAPER + [v[0] for v in VERDICT.values()] if a not in mesh.cell_data]
    if missing:
        die(f"{args.vtu} lacks cell-data arrays {missing}")
    if mesh.points.dtype != np.float64:
        print(f"warning: points are {mesh.points.dtype}; archmesh computed in float64")

    fail = Failures()
    n = mesh.n_cells

    # (a) VTK's numbers vs the verdict_* arrays and quality_verdict.
    vtk = vtk_quality(mesh, VERDICT.keys())
    qv = find_section(report, "quality_verdict")
    for measure, (array, key) in VERDICT.items():
        worst = compare_cells(fail, f"{array} vs VTK {measure}", mesh.cell_data[array], vtk[measure], args.tol_cell)
        print(f"(a) {array:<24} vs VTK {measure:<16} worst rel diff {worst:.3e} over {n} cells")
        ref = stats(vtk[measure])
        for s in ("avg", "std", "max", "min"):
            got = float(qv[key][s])
            if not rel_ok(got, ref[s], args.tol_stats):
                fail.add(f"quality_verdict.{key}.{s} = {got!r}, VTK gives {ref[s]!r}")
    got = float(qv["scaled_jacobian"]["min"])
    want = float(np.min(vtk["scaled_jacobian"]))
    if not abs(got - want) <= 1e-3:
        fail.add(f"quality_verdict.scaled_jacobian.min = {got!r}, VTK gives {want!r}")
    print(f"(a) quality_verdict.scaled_jacobian.min {got:.6g} vs VTK {want:.6g}")

    # (b) Paper metrics recomputed from points and connectivity.
    ours = paper_metrics(quad_corners(mesh))
    q = find_section(report, "quality")
    for m in PAPER:
        worst = compare_cells(fail, f"{m} vs numpy", mesh.cell_data[m], ours[m], args.tol_cell)
        ref = stats(ours[m])
        for s in ("avg", "std", "max", "min"):
            got = float(q[m][s])
            if not rel_ok(got, ref[s], args.tol_stats):
                fail.add(f"quality.{m}.{s} = {got!r}, numpy gives {ref[s]!r}")
        print(
            f"(b) {m:<17} avg {ref['avg']:.6g} std {ref['std']:.6g} max {ref['max']:.6g} "
            f"min {ref['min']:.6g}; per-cell worst diff {worst:.3e}"
        )

    # (c) Fluent's orthogonal quality, from points and connectivity.
    fluent = report.get("solver_checks", {}).get("fluent")
    if fluent is None:
        fail.add("report.json has no solver_checks.fluent")
    else:
        oq = orthogonal_quality(quad_corners(mesh))
        for s, want in (("min", float(oq.min())), ("avg", float(oq.mean()))):
            got = float(fluent[f"orthogonal_quality_{s}"])
            if not rel_ok(got, want, args.tol_stats):
                fail.add(f"solver_checks.fluent.orthogonal_quality_{s} = {got!r}, numpy gives {want!r}")
        print(f"(c) Fluent orthogonal quality min {oq.min():.6g} avg {oq.mean():.6g} (numpy)")
        if "fluent_orthogonal_quality" in mesh.cell_data:
            worst = compare_cells(
                fail, "fluent_orthogonal_quality vs numpy", mesh.cell_data["fluent_orthogonal_quality"], oq, args.tol_cell
            )
            print(f"(c) fluent_orthogonal_quality per-cell worst diff {worst:.3e}")
        else:
            fail.add("mesh.vtu has no fluent_orthogonal_quality")

    # (d) checkMesh's aspect ratio of each cell, from its corners.
    p = quad_corners(mesh)
    d = np.roll(p, -1, axis=1) - p
    sx, sy = np.abs(d[:, :, 1]).sum(axis=1), np.abs(d[:, :, 0]).sum(axis=1)
    ratio = np.maximum(sx, sy) / (np.minimum(sx, sy) + 1e-150)
    foam = report.get("solver_checks", {}).get("openfoam")
    if "checkmesh_aspect_ratio" not in mesh.cell_data or foam is None:
        fail.add("mesh.vtu has no checkmesh_aspect_ratio, or report.json no solver_checks.openfoam")
    else:
        worst = compare_cells(fail, "checkmesh_aspect_ratio vs numpy", mesh.cell_data["checkmesh_aspect_ratio"], ratio, args.tol_cell)
        if not rel_ok(float(foam["aspect_ratio_max"]), float(ratio.max()), args.tol_stats):
            fail.add(f"solver_checks.openfoam.aspect_ratio_max = {foam['aspect_ratio_max']!r}, numpy gives {ratio.max()!r}")
        print(f"(d) checkMesh aspect ratio max {ratio.max():.6g} (numpy); per-cell worst diff {worst:.3e}")

    if fail.items:
        print(f"FAILED: {len(fail.items)} mismatch(es)")
        sys.exit(1)
    print(f"OK: {n} quads agree with VTK and with the independent recomputation")


if __name__ == "__main__":
    main()
