"""Random blobs of overlapping ellipses meshed with low-Re layers, judged.

The skylines (scripts/skyline_sweep.py) are rectangles on pixel
boundaries; the occupant is the one curved drawing. This draws blobs of
3 to 6 rotated ellipses (400 x 500 pixels of 5 mm, the occupant's scale),
where ellipses meet in cusps and narrow fluid wedges, meshes each at
several starting cell sizes with the occupant's y+ = 3 sizing and 2 or 5
layers, and with 12 layers sized for y+ = 1, and requires of every run:

  - archmesh exits 0, or 1 with a one-line error (never a panic: exit
    code 70, or a thread dump);
  - every mesh it writes: checkMesh's "Mesh OK.", no inverted cell by
    VTK, report.json's `solver_checks` equal to checkMesh's figures and
    mesh.vtu's per-cell figures equal to its fields (as the skyline sweep
    requires), unless the run is listed in cases/blob_sweep.json as a known
    failure with its reason. A listed run that now passes fails the step
    too, so that the list stays true (remove it). Where the starting grid
    does not keep the drawing's topology (`stages.level.topology_preserved`,
    warned) the walls are not all the drawing's, but the mesh written is
    still a CFD mesh and is judged alike; the table says which runs those
    are.

Exits non-zero when a check fails. out/blobs/blobs.json lists every run.

    python scripts/blob_sweep.py --out out/blobs [--seeds 1-80] [--keep]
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
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))
from skyline_sweep import finish, measure, mesh_problems, seed_range  # noqa: E402

BINARY = ROOT / "target" / "release" / "archmesh"
KNOWN = ROOT / "cases" / "blob_sweep.json"
WIDTH, HEIGHT = 400, 500
CELLS = (0.02, 0.03, 0.045, 0.06)
# (layers, y+): two and five layers at the occupant's y+ = 3, and twelve
# thin ones at y+ = 1 (0.67 mm), as a low-Re wall-resolved mesh has.
LAYERS = {2: 3, 5: 3, 12: 1}
CASE = """# Random blob (scripts/blob_sweep.py), seed {seed}.
title = "Random blob, seed {seed}"
image = "blob.png"
pixel_size = 0.005

[mesh]
cell_size = {cell}
refine_levels = 2

[patches]
left = {{ name = "left", type = "symmetry" }}
right = {{ name = "right", type = "symmetry" }}
bottom = {{ name = "floor", type = "wall" }}
top = {{ name = "ceiling", type = "wall" }}
wall = {{ name = "body", type = "wall" }}

[boundary_layer]
yplus = {yplus}
velocity = 0.81
length = 1.0
density = 1.138
viscosity = 1.79e-5
layers = {layers}
growth = 1.2
"""


def draw_blob(seed: int, path: Path) -> None:
    """3–6 rotated ellipses, solid (black) on fluid (white), each pixel
    judged at its index (image rows from the top)."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:HEIGHT, 0:WIDTH]
    solid = np.zeros((HEIGHT, WIDTH), bool)
    for _ in range(rng.integers(3, 7)):
        cx, cy = rng.uniform(120, 280), rng.uniform(120, 380)
        a, b = rng.uniform(15, 80), rng.uniform(10, 60)
        t = rng.uniform(0, np.pi)
        dx, dy = cols - cx, rows - cy
        u = dx * np.cos(t) + dy * np.sin(t)
        v = -dx * np.sin(t) + dy * np.cos(t)
        solid |= (u / a) ** 2 + (v / b) ** 2 <= 1
    Image.fromarray(np.where(solid, 0, 255).astype(np.uint8), mode="L").save(path)


def run_key(seed: int, cell: float, layers: int) -> str:
    return f"seed {seed}, cell {cell} m, {layers} layers"


def judge(seed: int, cell: float, layers: int, out: Path, keep: bool) -> dict:
    run = out / f"b{seed}_{cell}_{layers}"
    if run.exists():
        shutil.rmtree(run)
    run.mkdir(parents=True)
    draw_blob(seed, run / "blob.png")
    case = CASE.format(seed=seed, cell=cell, layers=layers, yplus=LAYERS[layers])
    (run / "case.toml").write_text(case)
    mesh = run / "mesh"
    cmd = [str(BINARY), "mesh", str(run / "case.toml"), "--out", str(mesh), "--quiet", "--formats", "foam,vtu"]
    env = {k: v for k, v in os.environ.items() if k != "RUST_BACKTRACE"}
    done = subprocess.run(cmd, capture_output=True, text=True, env=dict(env, RAYON_NUM_THREADS="1"))
    row: dict = {"seed": seed, "cell_size": cell, "layers": layers, "exit": done.returncode}
    if done.returncode != 0:
        row["error"] = done.stderr.strip()
    else:
        row.update(measure(mesh))
    if not keep and not problems(row):
        shutil.rmtree(run)
    return row


def problems(row: dict) -> list[str]:
    """What is wrong with a run, known failures or not (empty: it passes)."""
    if row["exit"] != 0:
        one_line = "\n" not in row["error"] and row["error"].startswith("archmesh: error:")
        if row["exit"] == 1 and one_line:
            return []
        return [f"exit {row['exit']}: {row['error'].splitlines()[0] if row['error'] else 'no message'}"]
    return mesh_problems(row)


def verdict(row: dict, known: dict) -> tuple[str, bool]:
    """The run's line and whether it fails the step."""
    key = run_key(row["seed"], row["cell_size"], row["layers"])
    found = problems(row)
    if key in known:
        if found and row["exit"] == 0:
            return f"known failure ({known[key]}): " + " | ".join(found), False
        if found:
            return "FAIL: " + " | ".join(found), True
        return f"FAIL: listed as a known failure ({known[key]}) but passes: remove it from {KNOWN.name}", True
    if found:
        return "FAIL: " + " | ".join(found), True
    if row["exit"] != 0:
        return "refused: " + row["error"].removeprefix("archmesh: error: ")[:90], False
    if not row["topology_preserved"]:
        return "ok (the starting grid does not keep the topology: warned)", False
    return "ok", False


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "blobs")
    parser.add_argument("--seeds", default="1-80", help="seeds, '1-80' or '1,3,5'")
    parser.add_argument("--min-judged", type=int, default=650, help="fewest runs that must be judged")
    parser.add_argument("--keep", action="store_true", help="keep the outputs of the runs that pass")
    args = parser.parse_args()
    if shutil.which("checkMesh") is None:
        print("blob sweep: checkMesh is not on PATH; source OpenFOAM's etc/bashrc", file=sys.stderr)
        return 2
    known = {k["run"]: k["why"] for k in json.loads(KNOWN.read_text())["known_failures"]}
    jobs = [(s, c, n) for s in seed_range(args.seeds) for c in CELLS for n in LAYERS]
    args.out.mkdir(parents=True, exist_ok=True)
    with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        rows = list(pool.map(lambda job: judge(*job, args.out, args.keep), jobs))
    judged = failed = 0
    print(f"{'seed':>5} {'cell m':>6} {'layers':>6} {'cells':>7} {'min SJ':>7}  verdict")
    for row in rows:
        text, fails = verdict(row, known)
        failed += fails
        judged += row["exit"] == 0
        sj = row.get("min_scaled_jacobian", float("nan"))
        print(f"{row['seed']:>5} {row['cell_size']:>6} {row['layers']:>6} {row.get('cells', 0):>7} {sj:>7.3f}  {text}")
    return finish("blob sweep", args.out / "blobs.json", rows, judged, failed, args.min_judged)


if __name__ == "__main__":
    sys.exit(main())
