#!/usr/bin/env python3
"""Add the plots and the CFD section to the validation report.

Usage: validation_extras.py OUT   (OUT = out/validation)

For every run OUT/<case>/<run>/:
  - <case>_<run>_mesh.png: the mesh over the drawing with its zoomed inset at
    the sharpest wall corner, where the boundary layer shows (paper Fig. 6a/8a),
    after its preview.png has been read whole by Pillow (a decoder other than
    the one that wrote it) and found to hold paper, frame and edges;
  - <case>_<run>_histograms.png: the four quality histograms of report.json;
  - with cfd.json (written by run_openfoam_case.py): <case>_<run>_yplus.png,
    the wall y+ along the wall against x with the 30 and 300 lines (Fig. 7),
    and a CFD section in report.md / report.json beside the paper's Fig. 7.
The Reichstag's goal, a 30-300 share well above the paper's 43 %, and the
occupant's, y+ below 3 on over 90 % of the body's faces (beside Fig. 10), are
reported as met or missed. With OUT/heated_room/cfd.json, the buoyant
solver's run on the closed room is reported too, and with
OUT/heated_cavity/cavity.json the buoyant solvers' Nusselt numbers on de
Vahl Davis's cavity.
"""
import json
import shutil
import sys
import tomllib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def histograms(run_report, png):
    h = json.loads(run_report.read_text())["histograms"]
    fig, axes = plt.subplots(2, 2, figsize=(9, 6))
    for ax, (name, hist) in zip(axes.flat, h.items()):
        edges, counts = hist["edges"], hist["counts"]
        ax.bar(edges[:-1], counts, width=[b - a for a, b in zip(edges[:-1], edges[1:])], align="edge")
        ax.set_title(name.replace("_", " "))
        ax.set_yscale("log")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def yplus_plot(cfd, png):
    fig, ax = plt.subplots(figsize=(9, 4))
    for name, w in cfd["walls"].items():
        ax.scatter(w["x"], w["yplus"], s=4, label=name)
    for level in (3, 30, 300):
        ax.axhline(level, color="grey", lw=0.8, ls="--")
    ax.set_yscale("log")
    ax.set_xlabel("x along the wall, m")
    ax.set_ylabel("y+ (OpenFOAM yPlus)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def cfd_markdown(case, run, cfd, fig7, fig10_wall=None):
    lines = [f"### Real CFD: `{case}` run `{run}`", ""]
    lines.append(
        f"{cfd['solver']}"
        + (f" (the case is written for {cfd['application']})" if cfd.get("application", cfd["solver"]) != cfd["solver"] else "")
        + f": {cfd['iterations']} iterations, last initial residuals "
        + ", ".join(f"{k} {v:.1e}" for k, v in cfd["residuals"].items())
        + f"; max |U| {cfd['max_speed']:.2f} m/s (inlet {cfd['inlet_speed']:.2f} m/s)."
    )
    lines += ["", "| wall | faces | y+ min | mean | max | < 30 | 30–300 | > 300 | < 3 |", "|---|---|---|---|---|---|---|---|---|"]
    pct = lambda k, w: f"{w[k]} ({100 * w[k] / w['faces']:.1f} %)"  # noqa: E731
    for name, w in cfd["walls"].items():
        lines.append(
            f"| {name} | {w['faces']} | {w['min']:.2f} | {w['mean']:.2f} | {w['max']:.2f} | {pct('below_30', w)} | "
            f"{pct('between_30_300', w)} | {pct('above_300', w)} | {pct('below_3', w)} |"
        )
    if fig10_wall:
        lines.append(f"| paper Fig. 10 ({fig10_wall}) | | | | | | | | \"the majority\" |")
    if fig7:
        n = fig7["faces"]
        lines.append(
            f"| paper Fig. 7 | {n} | | | | {fig7['below_30']} ({100 * fig7['below_30'] / n:.1f} %) | "
            f"{fig7['between_30_300']} ({100 * fig7['between_30_300'] / n:.1f} %) | {fig7['above_300']} ({100 * fig7['above_300'] / n:.1f} %) | |"
        )
    lines.append("")
    return lines


# The preview's colours (src/preview.rs): paper, the inset's frame.
PAPER = (255, 255, 255)
FRAME = (220, 30, 30)


def check_preview(png):
    """The preview read by an independent decoder (Pillow, not the png crate
    that wrote it): every chunk's CRC and the image data whole, 8-bit RGB,
    1600 px wide, with paper, the inset's frame and dark edge pixels."""
    import numpy as np
    from PIL import Image

    try:
        with Image.open(png) as im:
            im.verify()
        with Image.open(png) as im:
            im.load()
            mode, width, height, a = im.mode, im.width, im.height, np.asarray(im)
    except (OSError, SyntaxError, ValueError) as e:
        sys.exit(f"{png}: not a readable PNG ({e}); rerun the case")
    if mode != "RGB" or width != 1600 or height < 16:
        sys.exit(f"{png}: a {mode} picture of {width} x {height} px, not a 1600 px wide RGB preview")
    paper = np.any(np.all(a == PAPER, axis=2))
    frame = np.any(np.all(a == FRAME, axis=2))
    edges = np.any(a.max(axis=2) < 100)
    if not (paper and frame and edges):
        sys.exit(f"{png}: no paper, inset frame or edge pixels; the preview is not drawn")


def drawing_wall(case):
    """The name of the patch on the drawing's walls (`[patches] wall`), if any."""
    table = tomllib.loads(Path("cases", case, "case.toml").read_text())
    wall = table.get("patches", {}).get("wall", {})
    return wall.get("name") if isinstance(wall, dict) else None


def main():
    out = Path(sys.argv[1])
    report_json = json.loads((out / "report.json").read_text())
    md = (out / "report.md").read_text().rstrip("\n").split("\n")
    md += ["", "## Plots and real CFD", ""]
    goals = []
    for case in report_json["cases"]:
        name = case["case"]
        reference = json.loads(Path("cases", name, "reference.json").read_text())
        fig7 = reference["paper"].get("fig7")
        for run in case["runs"]:
            d = out / name / run["name"]
            stem = f"{name}_{run['name']}"
            check_preview(d / "preview.png")
            shutil.copy(d / "preview.png", out / f"{stem}_mesh.png")
            histograms(d / "report.json", out / f"{stem}_histograms.png")
            plots = [f"{stem}_mesh.png", f"{stem}_histograms.png"]
            cfd_file = d / "cfd.json"
            if cfd_file.exists():
                cfd = json.loads(cfd_file.read_text())
                yplus_plot(cfd, out / f"{stem}_yplus.png")
                plots.append(f"{stem}_yplus.png")
                body = drawing_wall(name)
                fig10_wall = body if not fig7 and body in cfd["walls"] else None
                md += cfd_markdown(name, run["name"], cfd, fig7, fig10_wall)
                run["cfd"] = {k: v for k, v in cfd.items() if k != "walls"}
                run["cfd"]["walls"] = {w: {k: v for k, v in s.items() if k not in ("x", "y", "yplus")} for w, s in cfd["walls"].items()}
                if fig10_wall:
                    s = cfd["walls"][body]
                    share = s["below_3"] / s["faces"]
                    goals.append(f"{name} {run['name']} {body}: y+ below 3 on {100 * share:.1f} % of the faces, beside the paper's Fig. 10 (\"the majority falls under 3\") — goal (above 90 %) {'met' if share > 0.9 else 'missed'}")
                if fig7:
                    walls = [w for w in cfd["walls"] if w != "ground"]
                    for w in walls:
                        s = cfd["walls"][w]
                        share = s["between_30_300"] / s["faces"]
                        paper = fig7["between_30_300"] / fig7["faces"]
                        goals.append(f"{name} {run['name']} {w}: 30–300 share {100 * share:.1f} % against the paper's {100 * paper:.1f} % — goal (well above) {'met' if share > paper + 0.1 else 'missed'}")
            run["plots"] = plots
            md += [f"![{p}]({p})" for p in plots] + [""]
    if goals:
        md += ["### CFD goals", ""] + [f"- {g}" for g in goals] + [""]
    room_file = out / "heated_room" / "cfd.json"
    if room_file.exists():
        room = json.loads(room_file.read_text())
        res = ", ".join(f"{k} {v:.2e}" for k, v in room["residuals"].items())
        md += ["### The buoyant case on a closed room", "",
               f"`tests/data/heated_room` (floor 310 K, ceiling 300 K): {room['solver']} ran {room['iterations']} iterations; "
               f"last initial residuals {res}; max |U| {room['max_speed']:.3f} m/s (bound 0.93 m/s, the buoyancy velocity scale).", ""]
        report_json["heated_room"] = {k: v for k, v in room.items() if k != "walls"}
    cavity_file = out / "heated_cavity" / "cavity.json"
    if cavity_file.exists():
        cavity = json.loads(cavity_file.read_text())
        md += ["### The buoyant solvers on de Vahl Davis's heated cavity (Ra = 1e5)", "",
               "`tests/data/heated_cavity`, laminar; the mean Nusselt number on the hot wall (`scripts/buoyant_cavity.py`).", "",
               "| run | solver | mesh | iterations | Nu | against 4.519 |", "|---|---|---|---|---|---|"]
        for run_name, r in cavity["runs"].items():
            nu = r["nusselt"]
            md.append(f"| {run_name} | {r['solver']} | {r['mesh']} | {r['iterations']} | "
                      + (f"{nu:.4f} | {100 * (nu / cavity['reference_nusselt'] - 1):+.1f} % |" if nu is not None else "did not run to the end | |"))
        md.append("")
        report_json["heated_cavity"] = cavity
    report_json["cfd_goals"] = goals
    (out / "report.md").write_text("\n".join(md) + "\n")
    (out / "report.json").write_text(json.dumps(report_json, indent=2))
    for g in goals:
        print(g)


if __name__ == "__main__":
    main()
