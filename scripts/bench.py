#!/usr/bin/env python3
"""archmesh's performance benchmark, side by side with Gmsh (run it through
``scripts/bench``, which builds the release binary and the virtual
environment first).

Two families are meshed with the release binary, from about 10^4 to 10^7
quads:

* ``reichstag``: the Reichstag case (``cases/reichstag/case.toml``: two
  boundary layers sized for y+ = 30, the far-field extension) with the
  starting cell size shrunk step by step and its drawing re-rendered at 2 to
  4 px per starting cell;
* ``skyline``: a synthetic city skyline, dozens of rectangular buildings of
  random widths, heights and gaps on the ground (fixed seed), five boundary
  layers from a 0.01 m first height with growth 1.2, no extension.

Each size is meshed with 1 and with 2 threads (``RAYON_NUM_THREADS``), in
turn, ``--repeats`` times each (default 3; without ``--repeats`` and
``--small``, a size takes turns until its 2-thread runs add up to 2 s, at
most 15). The fastest run of each gives
the wall time, memory and files, and each stage's fastest time over the
repeats gives the stage figures: other work on the machine only adds time.
A run during which the hypervisor took CPU time from the machine (the steal
column of ``/proc/stat``) is run again, a few times at most; every try's
stolen seconds are kept in ``bench.json``.
The mesh files and preview of every run must be byte-identical or the
bench fails.
For each run the bench records the time of every stage (``report.json``),
quads per second for the meshing stages (input field to quality) and end to
end (process wall time, all three writers included), the peak resident
memory of the process (``/usr/bin/time``, its ``ru_maxrss``) per quad (also
less the memory floor, the peak of a run of about a thousand quads), each writer's
throughput in MB/s (``report.json``'s ``writes``; from the 1-thread run, where
each writer has the core to itself), all writers' MB/s together at 2 threads,
the speed-up from 1 to 2
threads per stage, and VTK's check of ``mesh.vtu`` (inverted cells, minimum
scaled Jacobian, triangles). The polyMesh is written binary, the default;
one more 1-thread run per family, at the size nearest a million quads,
writes it as ASCII (``--foam-format ascii``) for that writer's MB/s.

Gmsh meshes the skyline's polygon (the same one that draws the image) with
its best all-quad route with a boundary layer: the BoundaryLayer field with
``Quads = 1`` and the same first height, growth and layer count, a size
field graded like ours (wall size at the buildings, starting size away from
them) and Frontal-Delaunay for quads, by its two all-quad routes: Blossom
full-quad recombination, and Blossom recombination followed by the
subdivision of every element into quads. Its runs have a time limit; a run
that fails or overruns is recorded as such. VTK checks Gmsh's meshes as it
checks ours.

Outputs: ``out/bench/bench.json``, ``out/bench/bench.md`` (the tables) and
``out/bench/time_vs_quads.png`` (log-log, with a linear reference line).

``--small`` runs one tiny size of each family and a tiny Gmsh run, so that
CI exercises every code path in a few seconds; it asserts no timing.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import json
import os
import random
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
BIN = ROOT / "target" / "release" / "archmesh"
OUT = ROOT / "out" / "bench"
sys.path.insert(0, str(ROOT / "scripts"))

# The stages from the input field to the quality metrics ("meshing").
MESHING = ["field", "level", "contour", "untangle", "refine", "smooth", "layers", "extend", "quality"]
# The core mesher's stages (stages 1-6 of the mesher: input field to quality,
# without the boundary layer and the far field), whose rate the core
# mesher's own target reads.
CORE = [s for s in MESHING if s not in ("layers", "extend")]
# The stages the 2-thread speed-up target reads: those whose passes run on
# rayon's thread pool (refinement since its blocks were made parallel).
# The layers stage, parallel in its relaxing, is given per stage beside them.
PARALLEL = ["contour", "untangle", "refine", "smooth", "quality"]
GMSH_TIME_LIMIT_S = 240
# Gmsh's two all-quad routes: Blossom full-quad recombination, and Blossom
# followed by subdivision of every element into quads.
GMSH_VARIANTS = ["full-quad", "subdivision"]
MEGA = 1e6

# ---------------------------------------------------------------- families
# (starting cell size m, pixel size m) per run. The drawing is rendered at a
# resolution that grows with the mesh (2 to 4 px per starting cell), as a
# user would draw it: a fixed large image would charge the small meshes for
# pixels they do not use.
REICHSTAG_RUNS = [(1.6, 0.4), (0.8, 0.2), (0.4, 0.1), (0.2, 0.05), (0.1, 0.025), (0.06, 0.025), (0.035, 0.0175)]
REICHSTAG_SMALL = [(1.6, 0.1)]

SKYLINE_SEED = 20261213
SKYLINE_BUILDINGS = 40
# Every coordinate is a whole metre and every pixel size 1/2^k m, so the
# edges are pixel-aligned.
SKYLINE_RUNS = [(4.0, 1.0), (2.0, 0.5), (1.0, 0.25), (0.5, 0.125), (0.25, 0.0625), (0.15, 0.0625)]
SKYLINE_SMALL = [(8.0, 1.0)]
# The first-layer height follows the starting cell size (0.01 m at 4 m
# cells), so that the stack keeps its share of the wall cells at every size.
SKYLINE_FIRST_HEIGHT_PER_CELL = 0.0025
SKYLINE_LAYERS = 5
SKYLINE_GROWTH = 1.2
GMSH_MAX_QUADS = 1_500_000  # Gmsh is run on the skyline sizes up to this many of our quads

SKYLINE_CASE = """# Synthetic skyline for the benchmark (scripts/bench.py), seed {seed}.
title = "Synthetic skyline, {n} buildings, seed {seed}"
image = "{image}"
pixel_size = {px}

[mesh]
cell_size = {cell}
refine_levels = 2

[patches]
left = {{ name = "inlet", type = "velocity-inlet" }}
right = {{ name = "outlet", type = "pressure-outlet" }}
bottom = {{ name = "ground", type = "wall" }}
top = {{ name = "top", type = "symmetry" }}
wall = {{ name = "buildings", type = "wall" }}

[boundary_layer]
first_height = {h1}
layers = {layers}
growth = {growth}
"""


def skyline(seed: int = SKYLINE_SEED, count: int = SKYLINE_BUILDINGS):
    """Buildings (x0, x1, height) in whole metres and the domain (W, H).

    Python's Mersenne Twister with a fixed seed: ``random()`` gives the same
    stream on every platform and version.
    """
    rng = random.Random(seed)
    upstream, downstream, above = 60, 120, 60
    x, buildings = upstream, []
    for _ in range(count):
        w = 6 + int(rng.random() * 25)  # 6..30 m
        h = 8 + int(rng.random() * 53)  # 8..60 m
        buildings.append((x, x + w, h))
        x += w + 4 + int(rng.random() * 17)  # gaps of 4..20 m
    width = buildings[-1][1] + downstream
    height = max(b[2] for b in buildings) + above
    return buildings, (width, height)


def skyline_polygon(buildings, domain):
    """The fluid domain's boundary, counter-clockwise, and which of its
    edges are building walls (edge k runs from vertex k to k+1)."""
    width, height = domain
    pts = [(0.0, 0.0)]
    for x0, x1, h in buildings:
        pts += [(float(x0), 0.0), (float(x0), float(h)), (float(x1), float(h)), (float(x1), 0.0)]
    pts += [(float(width), 0.0), (float(width), float(height)), (0.0, float(height))]
    wall = []
    for k, a in enumerate(pts):
        b = pts[(k + 1) % len(pts)]
        on_ground = a[1] == 0.0 and b[1] == 0.0
        on_side = a[0] == b[0] and a[0] in (0.0, width)
        on_top = a[1] == b[1] == height
        wall.append(not (on_ground or on_side or on_top))
    return pts, wall


def draw_skyline(buildings, domain, px: float, path: Path) -> None:
    """Solid 0, fluid 255; edges fall on pixel boundaries (whole metres,
    pixel sizes of 1/2^k m), so the image is exact without anti-aliasing."""
    width, height = domain
    w, h = round(width / px), round(height / px)
    grey = np.full((h, w), 255, dtype=np.uint8)
    for x0, x1, bh in buildings:
        grey[h - round(bh / px) :, round(x0 / px) : round(x1 / px)] = 0
    Image.fromarray(grey, mode="L").save(path, format="PNG", compress_level=1)


def draw_reichstag(px: float, path: Path) -> None:
    import draw_cases as d

    grey = d.render(d.reichstag_inside, round(d.R_W / px), round(d.R_H / px), px)
    Image.fromarray(grey, mode="L").save(path, format="PNG", compress_level=1)


def prepare_inputs(small: bool):
    """Images and case files under out/bench/inputs; returns [(family,
    case path, cell size)]."""
    inputs = OUT / "inputs"
    inputs.mkdir(parents=True, exist_ok=True)
    runs = []
    text = (ROOT / "cases/reichstag/case.toml").read_text()
    for cell, px in REICHSTAG_SMALL if small else REICHSTAG_RUNS:
        image = inputs / f"reichstag_{px}.png"
        if not image.exists():
            if px == 0.1:
                shutil.copy(ROOT / "cases/reichstag/drawing.png", image)
            else:
                print(f"rendering the Reichstag at {px} m per pixel", flush=True)
                draw_reichstag(px, image)
        case = inputs / f"reichstag_{cell}.toml"
        case.write_text(
            text.replace('image = "drawing.png"', f'image = "{image.name}"').replace(
                "pixel_size = 0.1 ", f"pixel_size = {px} "
            )
        )
        runs.append(("reichstag", case, cell))

    buildings, domain = skyline()
    for cell, px in SKYLINE_SMALL if small else SKYLINE_RUNS:
        image = inputs / f"skyline_{px}.png"
        if not image.exists():
            draw_skyline(buildings, domain, px, image)
        case = inputs / f"skyline_{cell}.toml"
        case.write_text(
            SKYLINE_CASE.format(
                seed=SKYLINE_SEED,
                n=len(buildings),
                image=image.name,
                px=px,
                cell=cell,
                h1=SKYLINE_FIRST_HEIGHT_PER_CELL * cell,
                layers=SKYLINE_LAYERS,
                growth=SKYLINE_GROWTH,
            )
        )
        runs.append(("skyline", case, cell))
    return runs


# ------------------------------------------------------------ archmesh runs
def run_archmesh(case: Path, cell: float, out: Path, threads: int, extra: tuple = ()) -> dict:
    """One release-binary run; wall time and peak RSS of the process.

    The peak comes from /usr/bin/time (its child's wait4 ru_maxrss), not
    from this process's own wait4: Linux carries a process's high-water
    RSS across exec, so a child forked from this Python process (which has
    read large meshes with pyvista) would report Python's peak instead.
    """
    if out.exists():
        shutil.rmtree(out)
    rss_file = out.parent / f"{out.name}.rss"
    cmd = ["/usr/bin/time", "-f", "%M", "-o", str(rss_file), str(BIN), "mesh", str(case),
           "--out", str(out), "--quiet", "--max-cells", "40000000", *extra]
    if "reichstag" in case.name:
        cmd += ["--cell-size", str(cell)]
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    # The last run's files are flushed to disk first, so that their
    # writeback does not stall this run's writes and page faults (without
    # it the same run took 0.9 or 2.9 s, 0.4 or 2.3 s).
    os.sync()
    stolen = steal_seconds()
    start = time.perf_counter()
    proc = subprocess.run(cmd, env=env, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - start
    stolen = steal_seconds() - stolen
    if proc.returncode != 0:
        return {"error": proc.stderr.strip() or f"exit {proc.returncode}", "wall_s": wall}
    peak_kb = int(rss_file.read_text().split()[-1])
    rss_file.unlink()
    report = json.loads((out / "report.json").read_text())
    return {"wall_s": wall, "steal_s": stolen, "peak_rss_bytes": peak_kb * 1024,
            "report": report}


def steal_seconds() -> float:
    """CPU time the hypervisor has taken from this virtual machine so far,
    summed over its CPUs (the `steal` column of /proc/stat's `cpu` line, in
    USER_HZ ticks); 0 where the kernel does not count it."""
    try:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


# A run during which the hypervisor took more CPU time than this from the
# machine (seconds, over both CPUs) is run again, up to `STOLEN_RERUNS`
# times: on this machine such a run stalls for 1-2 s in one stage, most
# often the writes (a 5.1 s run took 7.4 and 8.0 s with 1.4-1.6 s
# stolen), and the stall is the host's, not the mesher's. Every run's
# stolen time is kept in bench.json.
STOLEN_LIMIT_S = 0.1
STOLEN_RERUNS = 3


def run_unstolen(case: Path, cell: float, out: Path, threads: int) -> dict:
    """`run_archmesh`, run again while the hypervisor stole time from it
    (see `STOLEN_LIMIT_S`); the last run is returned with every try's
    stolen seconds."""
    stolen = []
    for _ in range(1 + STOLEN_RERUNS):
        r = run_archmesh(case, cell, out, threads)
        if "error" in r:
            return r
        stolen.append(r["steal_s"])
        if r["steal_s"] <= STOLEN_LIMIT_S:
            break
    r["steal_s_of_tries"] = stolen
    return r


def stage_seconds(report: dict) -> dict:
    """Seconds per stage; retried stages are summed."""
    out: dict[str, float] = {}
    for t in report["timings"]:
        out[t["stage"]] = out.get(t["stage"], 0.0) + t["seconds"]
    return out


def fastest_stages(runs: list[dict]) -> dict:
    """Each stage's fastest time over repeated runs of one mesh (same
    bytes, same work). On this machine a stage of one run can take twice
    its time in the next (a neighbour's burst, writeback), so each stage
    takes its own minimum, as timing tools take the minimum of repeats."""
    stages = {k for r in runs for k in r}
    return {k: min(r[k] for r in runs if k in r) for k in sorted(stages)}


def stage_peaks(report: dict) -> dict:
    """The process's peak resident bytes at the end of each stage (its
    high-water mark, which only rises; the last entry of a retried stage)."""
    return {t["stage"]: t["peak_rss_bytes"] for t in report["timings"] if t.get("peak_rss_bytes")}


def smoother_looks(report: dict) -> int:
    """Points the smoother looked at in the run: the untangling's and the
    smoothing's sweeps, and the core's relaxation behind the layers (each
    look gathers a point's quads, finds its target and measures them)."""
    st = report["stages"]
    layer = report.get("boundary_layer") or {}
    return st["untangle"]["looks"] + st["smooth"]["looks"] + layer.get("smoother_looks", 0)


# The meshing stages whose work follows the image and the area, and those
# whose work follows the walls (the smoother's sweeps, the layer insertion).
AREA_STAGES = ["field", "level", "contour", "refine", "extend", "quality"]
WALL_STAGES = ["untangle", "smooth", "layers"]


def scaling_model(rows: list) -> dict:
    """Why the time per quad is not constant across sizes, from the runs.

    The meshing stages split in two. The area stages' time per quad should
    be about constant. The wall stages do whole-mesh passes (maps, checks,
    the search for distorted quads) plus the smoother's looks, so their time
    is fitted as a·quads + b·looks by least squares on the relative error,
    over every run of both families. Looks per quad fall as the cells get
    finer (the band along the walls is a smaller share of the mesh), so
    a + b·(looks per quad) is the wall stages' time per quad. With fewer
    than two runs there is no fit; with two (the CI's small bench) it is
    exact, so it tests nothing, and `determined` is false."""
    ok = [r for r in rows if "error" not in r]
    quads = np.array([r["quads"] for r in ok], dtype=float)
    looks = np.array([r["smoother_looks"] for r in ok], dtype=float)
    seconds = lambda names: np.array([sum(r["stage_s"].get(s, 0.0) for s in names) for r in ok])
    area, wall = seconds(AREA_STAGES), seconds(WALL_STAGES)
    model: dict = {"runs": len(ok), "determined": len(ok) > 2}
    if len(ok) < 2:
        return model
    x = np.stack([quads, looks], axis=1)
    (a, b) = np.linalg.lstsq(x / wall[:, None], np.ones(len(ok)), rcond=None)[0]
    predicted = x @ np.array([a, b])
    spread = lambda v: float(v.max() / v.min())
    model.update(
        wall_ns_per_quad=float(a) * 1e9,
        wall_ns_per_look=float(b) * 1e9,
        wall_worst_relative_error=float(np.max(np.abs(predicted - wall) / wall)),
        spread_us_per_quad=spread((area + wall) / quads),
        spread_area_us_per_quad=spread(area / quads),
        spread_wall_us_per_quad=spread(wall / quads),
        per_run=[
            {
                "family": r["family"],
                "cell_size_m": r["cell_size_m"],
                "looks_per_quad": float(l / q),
                "area_us_per_quad": float(ar / q * 1e6),
                "wall_us_per_quad": float(w / q * 1e6),
                "wall_us_per_quad_predicted": float(p / q * 1e6),
            }
            for r, q, l, ar, w, p in zip(ok, quads, looks, area, wall, predicted)
        ],
    )
    return model


def fmt_model(m: dict) -> str:
    if "per_run" not in m:
        return f"\nScaling model: no fit from {m['runs']} run(s).\n"
    lines = [
        "",
        f"Time per quad of the meshing stages spreads {m['spread_us_per_quad']:.2f}x across the {m['runs']} runs. "
        f"The area stages ({', '.join(AREA_STAGES)}) spread {m['spread_area_us_per_quad']:.2f}x; "
        f"the wall stages ({', '.join(WALL_STAGES)}) spread {m['spread_wall_us_per_quad']:.2f}x, and their time fits "
        f"a·quads + b·looks with a = {m['wall_ns_per_quad']:.0f} ns per quad and b = {m['wall_ns_per_look']:.0f} ns per smoother look "
        f"(least squares on the relative error; worst run off by {100 * m['wall_worst_relative_error']:.0f} %)."
        + ("" if m["determined"] else " Two runs for two unknowns: the fit is exact and tests nothing."),
        "",
        "| family | cell m | looks/quad | area µs/quad | wall µs/quad | wall µs/quad fitted |",
        "|---|---|---|---|---|---|",
    ]
    for r in m["per_run"]:
        lines.append(
            f"| {r['family']} | {r['cell_size_m']} | {r['looks_per_quad']:.2f} | {r['area_us_per_quad']:.2f}"
            f" | {r['wall_us_per_quad']:.2f} | {r['wall_us_per_quad_predicted']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def writer_throughput(report: dict) -> dict:
    """MB/s per format from the per-file writer times."""
    groups: dict[str, list[float]] = {}
    for w in report["writes"]:
        name = Path(w["path"]).name
        fmt = (
            "fluent" if name.endswith(".msh")
            else "vtu" if name.endswith(".vtu")
            else "openfoam" if "polyMesh" in w["path"]
            else None
        )
        if fmt is None:
            continue
        b, s = groups.setdefault(fmt, [0.0, 0.0])
        groups[fmt] = [b + w["bytes"], s + w["seconds"]]
    return {
        fmt: {"bytes": int(b), "seconds": s, "mb_per_s": b / MEGA / s if s > 0 else None}
        for fmt, (b, s) in sorted(groups.items())
    }


def page_cache_write_speed(folder: Path, megabytes: int) -> dict:
    """How fast this machine takes file data into its page cache: the same
    zeros written twice to a new file, removed in between. On a virtual
    machine the first pass can be several times slower than the second
    (each guest page touched for the first time costs the host a fault),
    and the writers' MB/s at large sizes are bounded by it."""
    block = bytes(1 << 20)
    speeds = []
    for _ in range(2):
        path = folder / "page_cache_probe.bin"
        start = time.perf_counter()
        with open(path, "wb") as f:
            for _ in range(megabytes):
                f.write(block)
        seconds = time.perf_counter() - start
        path.unlink()
        speeds.append(megabytes * (1 << 20) / MEGA / seconds)
    return {"megabytes": megabytes, "first_pass": speeds[0], "second_pass": speeds[1]}


def cpu_probe(megabytes: int) -> dict:
    """Yardsticks for the machine's speed that no archmesh code moves:
    SHA-256 over `megabytes` of zeros (hashlib's C code, which lets go of
    the GIL while it hashes), best of three, in MB/s: in one thread, and
    in two threads at once (their bytes over the wall time). The same
    binary's figures moved by up to 1.7x between two benches hours apart
    on this shared virtual machine, and its 2-thread speed-ups with them:
    the one-thread probe tells a slower core, the two-thread one a second
    core that is busy elsewhere. Taken before and after the runs and with
    each Gmsh row, they tell a slower machine from slower code, and a
    reused Gmsh row measured in another spell from one measured beside
    the runs."""
    block = bytes(1 << 20)

    def hash_all() -> None:
        h = hashlib.sha256()
        for _ in range(megabytes):
            h.update(block)

    def best_seconds(threads: int) -> float:
        best = float("inf")
        for _ in range(3):
            workers = [threading.Thread(target=hash_all) for _ in range(threads)]
            start = time.perf_counter()
            for w in workers:
                w.start()
            for w in workers:
                w.join()
            best = min(best, time.perf_counter() - start)
        return best

    mb = megabytes * (1 << 20) / MEGA
    return {"one_thread": mb / best_seconds(1), "two_threads": 2 * mb / best_seconds(2)}


def gmsh_probe_note(gmsh_rows: list) -> str:
    """The CPU probe beside the Gmsh rows, when they carry one (rows from a
    bench before the probe, reused, do not)."""
    probes = [g["cpu_probe_mb_per_s"]["one_thread"] for g in gmsh_rows
              if isinstance(g.get("cpu_probe_mb_per_s"), dict)]
    if not probes:
        return "; the Gmsh rows carry none" if gmsh_rows else ""
    reused = " (reused rows: their own bench's spell)" if any(g.get("reused") for g in gmsh_rows) else ""
    return f"; one thread {min(probes):.0f}–{max(probes):.0f} MB/s beside the Gmsh runs{reused}"


def all_writers_mb_per_s(report: dict) -> float | None:
    """Every written byte over the write stage's wall time (2 threads)."""
    total = sum(w["bytes"] for w in report["writes"])
    seconds = stage_seconds(report).get("write", 0.0)
    return total / MEGA / seconds if seconds > 0 else None


def mesh_digest(out: Path) -> str:
    """SHA-256 over the mesh files and the preview (not report.json, which
    holds timings)."""
    h = hashlib.sha256()
    files = [out / "mesh.msh", out / "mesh.vtu", out / "boundary.vtu", out / "preview.png"]
    files += sorted((out / "openfoam/constant/polyMesh").iterdir())
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def vtk_check(path: Path) -> dict:
    """VTK's verdict on a mesh file: cell types, inverted cells, min SJ."""
    import pyvista as pv

    mesh = pv.read(str(path))
    if isinstance(mesh, pv.MultiBlock):
        mesh = mesh.combine()
    types = np.asarray(mesh.celltypes)
    quads = int(np.count_nonzero(types == pv.CellType.QUAD))
    tris = int(np.count_nonzero(types == pv.CellType.TRIANGLE))
    sj = np.asarray(mesh.cell_quality("scaled_jacobian").cell_data["scaled_jacobian"])
    keep = (types == pv.CellType.QUAD) | (types == pv.CellType.TRIANGLE)
    sj = sj[keep]
    return {
        "quads": quads,
        "triangles": tris,
        "other_cells": int(types.size - quads - tris),
        "inverted": int(np.count_nonzero(sj <= 0.0)),
        "min_scaled_jacobian": float(sj.min()) if sj.size else None,
    }


def memory_floor() -> dict:
    """Peak resident memory of the smallest run: one 20 x 10 m block on a
    64 x 32 m ground (a few thousand quads), meshed with the skyline's
    settings, all writers and the preview. It is the process's fixed share
    (the program's code pages, thread pool, the preview's band of rows, the writers'
    buffers), which no mesh size pays per quad."""
    inputs = OUT / "inputs"
    inputs.mkdir(parents=True, exist_ok=True)
    grey = np.full((32, 64), 255, dtype=np.uint8)
    grey[22:, 20:40] = 0
    image = inputs / "floor.png"
    Image.fromarray(grey, mode="L").save(image, format="PNG")
    case = inputs / "floor.toml"
    text = SKYLINE_CASE.format(
        seed=SKYLINE_SEED, n=1, image=image.name, px=1.0, cell=4.0,
        h1=SKYLINE_FIRST_HEIGHT_PER_CELL * 4.0, layers=SKYLINE_LAYERS, growth=SKYLINE_GROWTH,
    )
    lines = text.splitlines()
    lines[:2] = ["# The benchmark's memory floor (scripts/bench.py): the smallest run.",
                 'title = "One block, the memory floor"']
    case.write_text("\n".join(lines) + "\n")
    r = run_archmesh(case, 4.0, OUT / "runs" / "floor", threads=2)
    if "error" in r:
        raise SystemExit(f"the memory floor run failed: {r['error']}")
    shutil.rmtree(OUT / "runs" / "floor")
    return {"quads": r["report"]["cells"], "peak_rss_bytes": r["peak_rss_bytes"]}


def ascii_polymesh_run(rows: list, family: str):
    """The polyMesh is binary by default; the ASCII writer's own throughput
    comes from one more 1-thread run, of the family's size nearest a
    million quads, with --foam-format ascii."""
    done = [r for r in rows if r["family"] == family and "error" not in r]
    if not done:
        return None
    r = min(done, key=lambda r: abs(math.log(r["quads"] / 1e6)))
    out = OUT / "runs" / f"{family}_{r['cell_size_m']}_ascii"
    print(f"archmesh {family} cell {r['cell_size_m']} m, 1 thread, --foam-format ascii", flush=True)
    run = run_archmesh(ROOT / r["case"], r["cell_size_m"], out, 1, ("--foam-format", "ascii"))
    if "error" in run:
        return {"family": family, "cell_size_m": r["cell_size_m"], "error": run["error"]}
    shutil.rmtree(out)
    return {
        "family": family,
        "cell_size_m": r["cell_size_m"],
        "quads": run["report"]["cells"],
        "wall_s": run["wall_s"],
        "writers": writer_throughput(run["report"]),
    }


def fmt_ascii(ascii_rows: list) -> str:
    lines = ["", "ASCII polyMesh (--foam-format ascii), 1 thread, each writer alone:", ""]
    for a in ascii_rows:
        if "error" in a:
            lines.append(f"- {a['family']} at {a['cell_size_m']} m: failed ({a['error']})")
            continue
        w = a["writers"].get("openfoam", {})
        lines.append(
            f"- {a['family']} at {a['cell_size_m']} m, {a['quads']:,} quads: polyMesh "
            f"{w.get('bytes', 0) / MEGA:.0f} MB at {w.get('mb_per_s') or 0:.0f} MB/s; "
            f"Fluent ASCII {a['writers'].get('fluent', {}).get('mb_per_s') or 0:.0f} MB/s"
        )
    return "\n".join(lines) + "\n"


# Unless --repeats is given (or --small), a size takes turns until its
# 2-thread runs add up to this (seconds of wall time), at most
# SHORT_RUN_TURNS: the fastest of three 50 ms runs differed by up to 1.5x
# between two benches on this machine, a slow spell of a few tens of
# milliseconds being a third of such a run, while the extra turns cost a
# few seconds at most per size.
SHORT_RUN_SECONDS = 2.0
SHORT_RUN_TURNS = 15


def turns_wanted(repeats: int, walls_2: list[float], extend_short: bool) -> int:
    """How many turns a size takes, given its 2-thread wall times so far:
    `repeats`, or with `extend_short` more for a run whose turns add up to
    less than SHORT_RUN_SECONDS, at most SHORT_RUN_TURNS."""
    if not extend_short or not walls_2 or sum(walls_2) >= SHORT_RUN_SECONDS:
        return max(repeats, len(walls_2))
    return max(repeats, min(SHORT_RUN_TURNS, len(walls_2) + 1))


def bench_archmesh(family: str, case: Path, cell: float, floor: dict, repeats: int,
                   extend_short: bool = False) -> dict:
    row: dict = {"family": family, "cell_size_m": cell, "case": str(case.relative_to(ROOT))}
    digests = set()
    walls: dict[int, list[float]] = {}
    stolen: dict[int, list[list[float]]] = {}
    best: dict[int, dict] = {}
    stage_runs: dict[int, list[dict]] = {2: [], 1: []}
    outs = {t: OUT / "runs" / f"{family}_{cell}_t{t}" for t in (2, 1)}
    # The fastest of the turns' runs (`turns_wanted`), as timing tools take the minimum:
    # other work on the machine only ever adds time. The two thread counts
    # take turns, so that a slow spell of the machine falls on both and
    # not on one side of the speed-up. Every run's mesh files must be the
    # same bytes.
    k = 0
    while k < turns_wanted(repeats, walls.get(2, []), extend_short):
        k += 1
        for threads in (2, 1):
            print(f"archmesh {family} cell {cell} m, {threads} thread(s), run {k}",
                  flush=True)
            r = run_unstolen(case, cell, outs[threads], threads)
            if "error" in r:
                row["error"] = r["error"]
                return row
            digests.add(mesh_digest(outs[threads]))
            walls.setdefault(threads, []).append(r["wall_s"])
            stolen.setdefault(threads, []).append(r["steal_s_of_tries"])
            stage_runs[threads].append(stage_seconds(r["report"]))
            if threads not in best or r["wall_s"] < best[threads]["wall_s"]:
                best[threads] = r
    row["turns"] = k
    r2, r1, out2 = best[2], best[1], outs[2]
    st2, st1 = fastest_stages(stage_runs[2]), fastest_stages(stage_runs[1])
    rep = r2["report"]
    quads = rep["cells"]
    meshing = sum(st2.get(s, 0.0) for s in MESHING)
    core = sum(st2.get(s, 0.0) for s in CORE)
    par2 = sum(st2.get(s, 0.0) for s in PARALLEL)
    par1 = sum(st1.get(s, 0.0) for s in PARALLEL)
    row.update(
        quads=quads,
        smoother_looks=smoother_looks(rep),
        retries=rep["stages"]["retries"],
        stage_s=st2,
        stage_peak_rss_bytes=stage_peaks(rep),
        meshing_s=meshing,
        wall_s=r2["wall_s"],
        meshing_quads_per_s=quads / meshing,
        core_s=core,
        core_quads_per_s=quads / core,
        end_to_end_quads_per_s=quads / r2["wall_s"],
        peak_rss_bytes=r2["peak_rss_bytes"],
        bytes_per_quad=r2["peak_rss_bytes"] / quads,
        bytes_per_quad_above_floor=(r2["peak_rss_bytes"] - floor["peak_rss_bytes"]) / quads,
        writers=writer_throughput(rep),
        # At 1 thread the files are written one after another, each writer
        # with the core to itself: its own throughput. At 2 threads three
        # writers share two cores, and each one's MB/s is about halved.
        writers_alone=writer_throughput(r1["report"]),
        writers_all_mb_per_s=all_writers_mb_per_s(rep),
        one_thread_stage_s=st1,
        one_thread_wall_s=r1["wall_s"],
        speedup_parallel_stages=par1 / par2 if par2 > 0 else None,
        speedup_per_stage={
            s: st1[s] / st2[s] for s in PARALLEL + ["layers"] if st2.get(s, 0) > 0 and s in st1
        },
        speedup_end_to_end=r1["wall_s"] / r2["wall_s"],
        identical_1_vs_2_threads=len(digests) == 1,
        wall_s_of_every_run={str(t): w for t, w in walls.items()},
        # Per repeat, the seconds stolen by the hypervisor in each try.
        steal_s_of_every_run={str(t): s for t, s in stolen.items()},
        vtk=vtk_check(out2 / "mesh.vtu"),
    )
    shutil.rmtree(OUT / "runs" / f"{family}_{cell}_t1")
    return row


# -------------------------------------------------------------------- Gmsh
def gmsh_worker(args) -> None:
    """Runs in a child process (so that a time limit can stop it): meshes the
    skyline polygon and prints one JSON line."""
    import gmsh

    buildings, domain = skyline()
    pts, wall = skyline_polygon(buildings, domain)
    wall_size, far_size = args.wall_size, args.far_size
    gmsh.initialize(interruptible=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.NumThreads", args.threads)
    gmsh.model.add("skyline")
    occ = gmsh.model.geo
    ids = [occ.addPoint(x, y, 0.0) for x, y in pts]
    lines = [occ.addLine(ids[k], ids[(k + 1) % len(ids)]) for k in range(len(ids))]
    loop = occ.addCurveLoop(lines)
    occ.addPlaneSurface([loop])
    occ.synchronize()
    walls = [c for c, w in zip(lines, wall) if w]
    # Convex roof corners get fans (made of quads with Quads = 1).
    roof_corners = []
    for k in range(len(pts)):
        if wall[k] and wall[k - 1]:
            a, b, c = pts[k - 1], pts[k], pts[(k + 1) % len(pts)]
            cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
            if cross < 0:  # a right turn on a counter-clockwise loop: convex solid corner
                roof_corners.append(ids[k])
    f = gmsh.model.mesh.field
    dist = f.add("Distance")
    f.setNumbers(dist, "CurvesList", walls)
    f.setNumber(dist, "Sampling", 200)
    thr = f.add("Threshold")
    f.setNumber(thr, "InField", dist)
    f.setNumber(thr, "SizeMin", wall_size)
    f.setNumber(thr, "SizeMax", far_size)
    f.setNumber(thr, "DistMin", far_size)
    f.setNumber(thr, "DistMax", 4 * far_size)
    f.setAsBackgroundMesh(thr)
    bl = f.add("BoundaryLayer")
    f.setNumbers(bl, "CurvesList", walls)
    f.setNumbers(bl, "FanPointsList", roof_corners)
    h1 = args.first_height
    f.setNumber(bl, "Size", h1)
    f.setNumber(bl, "Ratio", SKYLINE_GROWTH)
    thickness = h1 * (SKYLINE_GROWTH**SKYLINE_LAYERS - 1) / (SKYLINE_GROWTH - 1)
    f.setNumber(bl, "Thickness", thickness * 1.0001)
    f.setNumber(bl, "Quads", 1)
    f.setAsBoundaryLayer(bl)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.option.setNumber("Mesh.Algorithm", 8)  # Frontal-Delaunay for quads
    gmsh.option.setNumber("Mesh.RecombineAll", 1)
    if args.variant == "full-quad":
        gmsh.option.setNumber("Mesh.RecombinationAlgorithm", 3)  # Blossom full-quad
    else:
        # Blossom, then every element split into quads: Gmsh's other
        # all-quad route (full-quad leaves triangles next to the layer).
        gmsh.option.setNumber("Mesh.RecombinationAlgorithm", 1)
        gmsh.option.setNumber("Mesh.SubdivisionAlgorithm", 1)
    start = time.perf_counter()
    gmsh.model.mesh.generate(2)
    seconds = time.perf_counter() - start
    counts = {}
    for etype in gmsh.model.mesh.getElementTypes(2):
        name = gmsh.model.mesh.getElementProperties(etype)[0]
        counts[name] = len(gmsh.model.mesh.getElementsByType(etype)[0])
    gmsh.write(args.out)
    gmsh.finalize()
    print(json.dumps({"seconds": seconds, "elements_by_type": counts}))


def bench_gmsh(ours: dict, variant: str, threads: int) -> dict:
    """Gmsh on the skyline at a size comparable to our run `ours`."""
    cell = ours["cell_size_m"]
    # Our starting size away from the walls and our wall size (2 levels of
    # 1:3 refinement). Both routes split every element in four, so Gmsh is
    # given twice the size, as its manual advises.
    far, wall = 2 * cell, 2 * cell / 9
    out = OUT / "runs" / f"gmsh_{variant}_{cell}.vtk"
    cmd = [sys.executable, __file__, "gmsh-worker", "--wall-size", str(wall), "--variant", variant,
           "--far-size", str(far), "--threads", str(threads), "--out", str(out),
           "--first-height", str(SKYLINE_FIRST_HEIGHT_PER_CELL * cell)]
    row = {"variant": variant, "cell_size_m": cell, "first_height_m": SKYLINE_FIRST_HEIGHT_PER_CELL * cell, "wall_size_m": wall / 2, "far_size_m": far / 2, "threads": threads}
    start = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=GMSH_TIME_LIMIT_S)
    except subprocess.TimeoutExpired:
        row.update(status=f"timed out after {GMSH_TIME_LIMIT_S} s")
        return row
    row["wall_s"] = time.perf_counter() - start
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
        row.update(status="failed", error=" | ".join(tail))
        return row
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    elements = sum(result["elements_by_type"].values())
    row.update(
        status="ok",
        mesh_s=result["seconds"],
        elements=elements,
        elements_by_type=result["elements_by_type"],
        elements_per_s=elements / result["seconds"],
        vtk=vtk_check(out),
    )
    row["ratio_elements_per_s"] = ours["meshing_quads_per_s"] / row["elements_per_s"]
    out.unlink()
    return row


# ------------------------------------------------------------------ report
def fmt_table(rows, gmsh_rows) -> str:
    lines = [
        "| family | cell m | quads | " + " | ".join(MESHING) + " | preview s | write s | looks/quad | meshing q/s | core q/s | end-to-end q/s | B/quad | B/quad above floor | fluent MB/s | vtu MB/s | foam MB/s | all writers MB/s | 2-thread speed-up | identical | inverted | min SJ (VTK) |",
        "|" + "---|" * (len(MESHING) + 19),
    ]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['family']} | {r['cell_size_m']} | error: {r['error']} |")
            continue
        st = r["stage_s"]
        w = r["writers_alone"]
        mbs = lambda k: f"{w[k]['mb_per_s']:.0f}" if k in w and w[k]["mb_per_s"] else "-"
        lines.append(
            f"| {r['family']} | {r['cell_size_m']} | {r['quads']:,} | "
            + " | ".join(f"{st.get(s, 0.0):.3f}" for s in MESHING)
            + f" | {st.get('preview', 0.0):.3f} | {st.get('write', 0.0):.3f} | {r['smoother_looks'] / r['quads']:.2f} | {r['meshing_quads_per_s']:,.0f} | {r['core_quads_per_s']:,.0f} | {r['end_to_end_quads_per_s']:,.0f}"
            + f" | {r['bytes_per_quad']:.0f} | {r['bytes_per_quad_above_floor']:.0f} | {mbs('fluent')} | {mbs('vtu')} | {mbs('openfoam')} | {r['writers_all_mb_per_s']:.0f}"
            + f" | {r['speedup_parallel_stages']:.2f} | {r['identical_1_vs_2_threads']}"
            + f" | {r['vtk']['inverted']} | {r['vtk']['min_scaled_jacobian']:.3f} |"
        )
    lines += ["", "| Gmsh route | cell m | archmesh quads | archmesh q/s | Gmsh status | Gmsh elements | Gmsh s | Gmsh el/s | Gmsh triangles | Gmsh inverted | Gmsh min SJ | ratio |", "|" + "---|" * 12]
    for g in gmsh_rows:
        ours = g["ours"]
        if g.get("status") != "ok":
            lines.append(f"| {g['variant']} | {g['cell_size_m']} | {ours['quads']:,} | {ours['meshing_quads_per_s']:,.0f} | {g['status']} {g.get('error', '')} | | | | | | | |")
            continue
        v = g["vtk"]
        lines.append(
            f"| {g['variant']} | {g['cell_size_m']} | {ours['quads']:,} | {ours['meshing_quads_per_s']:,.0f} | ok | {g['elements']:,} | {g['mesh_s']:.2f}"
            f" | {g['elements_per_s']:,.0f} | {v['triangles']} | {v['inverted']} | {v['min_scaled_jacobian']:.3f} | {g['ratio_elements_per_s']:.0f}x |"
        )
    return "\n".join(lines) + "\n"


# Every stage in the order a run takes them: the preview is drawn from the
# drawn mesh, before the extension and the quality stage; the checks build
# the writers' face list and take the solvers' checks on it, before the
# files (mesh.vtu holds the checks cell by cell).
STAGES = MESHING[:-2] + ["preview"] + MESHING[-2:] + ["model", "checks", "write"]


def fmt_stage_table(rows) -> str:
    """Per run and stage: quads per second through the stage (the run's
    quads over the stage's time) and the process's peak resident memory at
    the stage's end, in MB."""
    lines = [
        "",
        "Per stage (2 threads): quads per second through the stage, in millions, and the peak resident memory at its end, MB (the high-water mark only rises: a stage whose figure rises set it).",
        "",
        "| family | cell m | quads | " + " | ".join(STAGES) + " |",
        "|" + "---|" * (len(STAGES) + 3),
    ]
    for r in rows:
        if "error" in r:
            continue
        st, pk = r["stage_s"], r.get("stage_peak_rss_bytes", {})
        # A stage that did nothing (refine with no levels) has no rate.
        rate = lambda s: f"{r['quads'] / st[s] / 1e6:.1f}M" if st.get(s, 0) >= 1e-4 else "-"
        cell = lambda s: f"{rate(s)} / {pk[s] / MEGA:.0f}" if s in pk else "-"
        lines.append(f"| {r['family']} | {r['cell_size_m']} | {r['quads']:,} | " + " | ".join(cell(s) for s in STAGES) + " |")
    return "\n".join(lines) + "\n"


def plot(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    ok = [r for r in rows if "error" not in r]
    for fam, marker in (("reichstag", "o"), ("skyline", "s")):
        rs = sorted((r for r in ok if r["family"] == fam), key=lambda r: r["quads"])
        if not rs:
            continue
        q = [r["quads"] for r in rs]
        ax.loglog(q, [r["meshing_s"] for r in rs], marker + "-", label=f"{fam}: meshing")
        ax.loglog(q, [r["wall_s"] for r in rs], marker + "--", label=f"{fam}: end to end")
    if ok:
        qs = np.array([min(r["quads"] for r in ok), max(r["quads"] for r in ok)], dtype=float)
        ax.loglog(qs, qs / 1e6, "k:", label="linear: 1 million quads/s")
    ax.set_xlabel("quads")
    ax.set_ylabel("seconds (2 threads)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command")
    w = sub.add_parser("gmsh-worker")
    w.add_argument("--wall-size", type=float, required=True)
    w.add_argument("--far-size", type=float, required=True)
    w.add_argument("--threads", type=int, default=1)
    w.add_argument("--first-height", type=float, required=True)
    w.add_argument("--out", required=True)
    w.add_argument("--variant", choices=GMSH_VARIANTS, required=True)
    ap.add_argument("--small", action="store_true", help="one tiny size per family (CI)")
    ap.add_argument("--no-gmsh", action="store_true", help="skip the Gmsh side")
    ap.add_argument("--repeats", type=int, default=None,
                    help="runs per size and thread count, exactly; the fastest run and each stage's fastest time are kept (default 3, or without --repeats more for short runs, until a size's 2-thread runs add up to 2 s, at most 15; 1 with --small)")
    ap.add_argument(
        "--reuse-gmsh",
        action="store_true",
        help="take the Gmsh rows from the last out/bench/bench.json (Gmsh does not change with archmesh)",
    )
    args = ap.parse_args()
    if args.command == "gmsh-worker":
        gmsh_worker(args)
        return 0
    if args.small:
        # The test command runs the small bench: it must not overwrite the
        # figures of a full run.
        global OUT
        OUT = ROOT / "out" / "bench-small"

    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "runs").mkdir(exist_ok=True)
    disk = page_cache_write_speed(OUT / "runs", 256 if args.small else 2048)
    probe_mb = 64 if args.small else 512
    probe_before = cpu_probe(probe_mb)
    floor = memory_floor()
    repeats = args.repeats if args.repeats is not None else (1 if args.small else 3)
    # A --repeats given is kept to; the CI's small bench stays one turn.
    extend_short = args.repeats is None and not args.small
    rows = [bench_archmesh(f, c, cell, floor, repeats, extend_short)
            for f, c, cell in prepare_inputs(args.small)]
    ascii_rows = [ascii_polymesh_run(rows, family) for family in ("reichstag", "skyline")]
    ascii_rows = [a for a in ascii_rows if a is not None]
    gmsh_rows = []
    previous = OUT / "bench.json"
    if args.reuse_gmsh and previous.exists():
        by_cell = {r["cell_size_m"]: r for r in rows if r["family"] == "skyline" and "error" not in r}
        for g in json.loads(previous.read_text())["gmsh"]:
            ours = by_cell.get(g["cell_size_m"])
            if ours is None:
                continue
            g["ours"] = {k: ours[k] for k in ("quads", "meshing_quads_per_s", "wall_s")}
            if g.get("status") == "ok":
                g["ratio_elements_per_s"] = ours["meshing_quads_per_s"] / g["elements_per_s"]
            g["reused"] = True
            gmsh_rows.append(g)
    elif not args.no_gmsh:
        for r in rows:
            if r["family"] != "skyline" or "error" in r or r["quads"] > GMSH_MAX_QUADS:
                continue
            for variant in GMSH_VARIANTS:
                print(f"gmsh {variant} skyline at cell {r['cell_size_m']} m", flush=True)
                g = bench_gmsh(r, variant, threads=2)
                g["cpu_probe_mb_per_s"] = cpu_probe(probe_mb)
                g["ours"] = {k: r[k] for k in ("quads", "meshing_quads_per_s", "wall_s")}
                gmsh_rows.append(g)
    model = scaling_model(rows)
    probe = {"megabytes": probe_mb, "before_runs": probe_before, "after_runs": cpu_probe(probe_mb)}
    result = {
        "machine": {
            "cpus": os.cpu_count(),
            "note": "times with RAYON_NUM_THREADS=2 unless named one_thread",
            "page_cache_write_mb_per_s": disk,
            "cpu_probe_sha256_mb_per_s": probe,
            "memory_floor": floor,
        },
        "small": args.small,
        "runs": rows,
        "scaling_model": model,
        "ascii_polymesh": ascii_rows,
        "gmsh": gmsh_rows,
    }
    (OUT / "bench.json").write_text(json.dumps(result, indent=1))
    table = fmt_table(rows, gmsh_rows) + fmt_stage_table(rows) + fmt_model(model) + fmt_ascii(ascii_rows) + (
        f"\nPage cache, {disk['megabytes']} MB of zeros to a new file before the runs: "
        f"{disk['first_pass']:.0f} MB/s, then {disk['second_pass']:.0f} MB/s written again.\n"
        f"CPU probe (SHA-256 of {probe_mb} MB, best of 3; no archmesh code), one thread / two threads at once: "
        f"{probe['before_runs']['one_thread']:.0f} / {probe['before_runs']['two_threads']:.0f} MB/s before the runs, "
        f"{probe['after_runs']['one_thread']:.0f} / {probe['after_runs']['two_threads']:.0f} MB/s after"
        f"{gmsh_probe_note(gmsh_rows)}.\n"
        f"Memory floor (the smallest run, {floor['quads']:,} quads): "
        f"{floor['peak_rss_bytes'] / MEGA:.1f} MB peak resident; \"above floor\" is the peak less this.\n"
    )
    (OUT / "bench.md").write_text(table)
    plot(rows, OUT / "time_vs_quads.png")
    print(table)
    print(f"wrote {OUT / 'bench.json'}, bench.md, time_vs_quads.png")
    bad = [r for r in rows if "error" in r or not r["identical_1_vs_2_threads"] or r["vtk"]["inverted"]]
    for r in bad:
        print(f"FAILED: {r['family']} cell {r['cell_size_m']} m: "
              + (r.get("error") or ("output differs between 1 and 2 threads" if not r["identical_1_vs_2_threads"] else "VTK finds inverted cells")),
              file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
