//! Degenerate drawings, one named regression test each (images in
//! tests/data/degenerate/, drawn by scripts/draw_degenerate.py): each must
//! mesh validly — all quads, conforming, no inverted cell, a scaled
//! Jacobian above 0.25, and checkMesh OK where OpenFOAM is loaded — with
//! the documented warnings.
use std::path::{Path, PathBuf};
use std::process::Command;

fn image(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/degenerate")
        .join(name)
}

/// The report.json a run wrote into `out`.
fn report_of(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap()
}

/// Meshes the image; returns report.json and the output folder.
fn mesh(name: &str) -> (serde_json::Value, tempfile::TempDir) {
    mesh_with(name, &[])
}

/// `archmesh mesh` on a test image at 0.1 m per pixel into a fresh `out`.
fn archmesh_on(name: &str, extra: &[&str], out: &Path) -> std::process::Output {
    let _ = std::fs::remove_dir_all(out);
    Command::new(env!("CARGO_BIN_EXE_archmesh"))
        .args([
            "mesh",
            image(name).to_str().unwrap(),
            "--pixel-size",
            "0.1",
            "--quiet",
        ])
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .expect("runs")
}

/// The run's report, and its directory (removed when dropped).
fn mesh_with(name: &str, extra: &[&str]) -> (serde_json::Value, tempfile::TempDir) {
    let tmp = scratch(name);
    let out = tmp.path().join("out");
    let run = archmesh_on(name, extra, &out);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{name}: {stderr}");
    let report = report_of(&out);
    assert_eq!(report["inverted_cells"], 0, "{name}");
    let sj = report["quality"]["scaled_jacobian"]["min"]
        .as_f64()
        .unwrap();
    // Above the paper's own minimum (0.21): these drawings are meant to be
    // hard; the fuzz-found one with 1-px fluid channels reaches 0.296.
    assert!(sj > 0.25, "{name}: min scaled Jacobian {sj}");
    check_mesh(name, &out);
    (report, tmp)
}

/// A fresh directory for one run, removed when the guard is dropped.
fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("archmesh-degenerate-{name}-"))
        .tempdir()
        .expect("scratch dir")
}

/// checkMesh on the OpenFOAM case when OpenFOAM's environment is loaded
/// (and the figures it prints must be report.json's `solver_checks`);
/// reported as skipped otherwise, a failure with ARCHMESH_REQUIRE_TOOLS=1.
fn check_mesh(name: &str, out: &Path) {
    let Some((success, log)) = checkmesh_log(name, out) else {
        return;
    };
    assert!(success && log.contains("Mesh OK."), "{name}: {log}");
    let report = report_of(out);
    let foam = &report["solver_checks"]["openfoam"];
    for (printed, key) in [
        ("Mesh non-orthogonality Max: ", "non_orthogonality_max_deg"),
        (" average: ", "non_orthogonality_avg_deg"),
        ("Max skewness = ", "skewness_max"),
        ("Max aspect ratio = ", "aspect_ratio_max"),
    ] {
        let (theirs, printed_to) = checkmesh_figure(&log, printed, out);
        let ours = foam[key].as_f64().unwrap();
        assert!(
            (ours - theirs).abs() <= 1e-8 * theirs.abs() + printed_to,
            "{name}: {key} {ours} in report.json, checkMesh printed {theirs}"
        );
    }
}

/// checkMesh's exit status and log on `out`'s OpenFOAM case; None (and
/// "SKIPPED" printed) when OpenFOAM's environment is not loaded, a failure
/// with ARCHMESH_REQUIRE_TOOLS=1.
fn checkmesh_log(name: &str, out: &Path) -> Option<(bool, String)> {
    if std::env::var_os("WM_PROJECT_DIR").is_none() {
        assert!(
            std::env::var("ARCHMESH_REQUIRE_TOOLS").as_deref() != Ok("1"),
            "OpenFOAM is required but not loaded"
        );
        eprintln!("SKIPPED: checkMesh for {name} (OpenFOAM not loaded)");
        return None;
    }
    let run = Command::new("checkMesh")
        .arg("-case")
        .arg(out.join("openfoam"))
        .output()
        .expect("checkMesh runs");
    Some((
        run.status.success(),
        String::from_utf8_lossy(&run.stdout).into_owned(),
    ))
}

/// The number checkMesh prints after `label` (its first occurrence), and
/// half a unit of its last significant digit: checkMesh prints as many as
/// the case's controlDict's writePrecision, trailing zeros dropped.
fn checkmesh_figure(log: &str, label: &str, out: &Path) -> (f64, f64) {
    let at = log
        .find(label)
        .unwrap_or_else(|| panic!("no {label:?} in {log}"))
        + label.len();
    let text = log[at..].split_whitespace().next().unwrap();
    let value: f64 = text.trim_end_matches([',', '.']).parse().unwrap();
    let control = std::fs::read_to_string(out.join("openfoam/system/controlDict")).unwrap();
    let digits: i32 = control
        .lines()
        .find_map(|l| l.trim().strip_prefix("writePrecision"))
        .map(|rest| rest.trim().trim_end_matches(';').parse().unwrap())
        .expect("writePrecision in controlDict");
    let half_unit = if value == 0.0 {
        1e-12
    } else {
        0.5 * 10f64.powi(value.abs().log10().floor() as i32 - digits + 1)
    };
    (value, half_unit)
}

fn warnings(report: &serde_json::Value) -> Vec<String> {
    report["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect()
}

#[test]
fn one_pixel_lines_mesh() {
    let (r, _) = mesh("one_pixel_lines.png");
    assert!(r["cells"].as_u64().unwrap() > 100);
}

#[test]
fn a_pinch_at_one_pixel_corner_meshes() {
    mesh("pinch.png");
}

#[test]
fn a_hole_in_a_solid_is_filled_with_a_warning() {
    // Policy: fluid that does not reach the main flow region is filled as
    // solid, and the warning says where.
    let (r, _) = mesh("hole_with_island.png");
    assert!(
        warnings(&r).iter().any(|w| w.contains("fluid pocket")),
        "{r}"
    );
}

#[test]
fn an_enclosed_courtyard_is_filled_with_a_warning() {
    let (r, _) = mesh("courtyard.png");
    assert!(
        warnings(&r).iter().any(|w| w.contains("filled as solid")),
        "{r}"
    );
}

#[test]
fn specks_are_removed_with_warnings() {
    let (r, _) = mesh("specks.png");
    assert!(warnings(&r).len() >= 5, "{r}");
}

/// The run ended on its first grid, without changing grids (grids of 3 px
/// and finer start with the clean-up layer kept whole at convex corners).
fn meshed_on_the_first_grid(r: &serde_json::Value, grid_px: f64) {
    assert_eq!(r["stages"]["start_cell_px"].as_f64(), Some(grid_px), "{r}");
    let retries = r["stages"]["retries"].as_array().unwrap();
    assert!(retries.is_empty(), "{r}");
}

#[test]
fn solids_touching_the_frame_mesh() {
    // The 10 px block on the ground puts its top corners on the 2 px
    // grid's vertices. Each corner's one fluid quad has a reflex angle
    // there; the clean-up layer halving itself under it failed this grid and
    // every finer one. Kept whole there, the 2 px grid meshes.
    let (r, _) = mesh("touching_frame.png");
    meshed_on_the_first_grid(&r, 2.0);
    // Issue 2's bound (0.53 with 10 sweeps after refinement, 0.48 with 6).
    let sj = r["quality"]["scaled_jacobian"]["min"].as_f64().unwrap();
    assert!(sj >= 0.4, "min scaled Jacobian {sj}");
}

#[test]
fn a_convex_corner_on_a_one_and_a_two_pixel_grid_meshes() {
    // The Reichstag's corner tower (x 20–40 m of the case drawing): its
    // pixel-aligned top corner at (30, 28) m lies on the vertices of the
    // 1 and 2 px grids. Both used to fail and fall back to 0.5 px.
    for (cell, px) in [("0.2", 2.0), ("0.1", 1.0)] {
        let (r, _) = mesh_with("tower_corner.png", &["--cell-size", cell]);
        meshed_on_the_first_grid(&r, px);
        let sj = r["quality"]["scaled_jacobian"]["min"].as_f64().unwrap();
        assert!(sj > 0.5, "{cell} m cells: min scaled Jacobian {sj}");
    }
}

#[test]
fn a_noisy_jpeg_scan_meshes() {
    mesh("noisy_scan.jpg");
}

#[test]
fn an_extreme_aspect_ratio_meshes() {
    let (r, _) = mesh("extreme_aspect.png");
    let b = r["bounds"].as_array().unwrap();
    let (w, h) = (b[2].as_f64().unwrap(), b[3].as_f64().unwrap());
    approx::assert_relative_eq!(w / h, 400.0 / 12.0, max_relative = 1e-9);
}

#[test]
fn a_solid_reaching_a_side_refuses_that_sides_extension() {
    // Found by fuzzing: the solid fills the right side from the ground up
    // to 0.93 m; the fluid's chain on that side stopped short of the
    // corner and the extension left an untagged boundary point. Now the
    // drawing meshes as it is, and extending it is refused with where.
    mesh("fuzz_right_side_touch.bmp");
    let tmp = scratch("extend");
    let out = tmp.path().join("out");
    let run = archmesh_on("fuzz_right_side_touch.bmp", &["--extend"], &out);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(
        err.contains("Right side") && err.contains("cannot be extended"),
        "{err}"
    );
    assert!(!out.exists(), "nothing written");
}

/// A random skyline 714 px wide on 2.8 px starting cells (1 m pixels):
/// 714 / 2.8 is 255.00000000000003 in floating point, and a 256th column
/// of cells beyond the image left the last column's vertices off the
/// frame and untagged, so the clean-up layer's walk of the boundary ran
/// off its ring and archmesh panicked (exit 70). The grid now counts 255.
#[test]
fn a_drawing_a_whole_number_of_cells_wide_in_rounding_meshes() {
    let name = "skyline_714px.png";
    let tmp = scratch(name);
    let out = tmp.path().join("out");
    let run = Command::new(env!("CARGO_BIN_EXE_archmesh"))
        .args(["mesh", image(name).to_str().unwrap(), "--pixel-size", "1"])
        .args(["--cell-size", "2.8", "--quiet", "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{name}: {stderr}");
    let report = report_of(&out);
    assert_eq!(report["inverted_cells"], 0);
    assert_eq!(report["stages"]["start_cell_px"], 2.8);
    check_mesh(name, &out);
}

/// Two boundary layers from 2 mm.
const TWO_LAYERS: [&str; 4] = ["--layers", "2", "--first-height", "0.002"];

/// `archmesh mesh` on the pinched blob (the blob sweep's seed 152, 5 mm
/// pixels) on 0.06 m starting cells, into `out`; `extra` gives its
/// boundary layers (growth 1.2).
fn mesh_pinched_blob(out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_archmesh"))
        .args([
            "mesh",
            image("blob_pinch.png").to_str().unwrap(),
            "--pixel-size",
            "0.005",
        ])
        .args(["--cell-size", "0.06", "--refine-levels", "2"])
        .args(["--growth", "1.2", "--quiet"])
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .expect("runs")
}

/// The pinched blob on 0.06 m starting cells cannot keep the fluid gap its
/// two lobes pinch: two faces come out highly skew (17.4), and checkMesh
/// would fail the mesh. The run builds it again from 0.03 m cells, which
/// pass, writes that mesh and says so; checkMesh passes it. With
/// `--require-solver-checks` the finer mesh passes the gate.
#[test]
fn a_mesh_checkmesh_would_fail_is_built_again_from_finer_cells() {
    let name = "blob_pinch.png";
    let tmp = scratch(name);
    for (dir, extra) in [
        ("finer", &[][..]),
        ("gated", &["--require-solver-checks"][..]),
    ] {
        let out = tmp.path().join(dir);
        let done = mesh_pinched_blob(&out, &[&TWO_LAYERS[..], extra].concat());
        let stderr = String::from_utf8_lossy(&done.stderr);
        assert!(done.status.success(), "{dir}: {stderr}");
        let report = report_of(&out);
        assert_eq!(report["stages"]["start_cell_px"], 6.0, "{dir}");
        let foam = &report["solver_checks"]["openfoam"];
        assert!(
            foam["skewness_max"].as_f64().unwrap() < 4.0,
            "{dir}: {foam}"
        );
        let notes = warnings(&report);
        assert!(
            notes.iter().any(|w| w.starts_with(
                "the mesh on 6.000e-2 m starting cells fails the solvers' checks (checkMesh: 2 faces of OpenFOAM skewness above 4"
            ) && w.ends_with("rebuilt from 3.000e-2 m cells, which pass them")),
            "{dir}: {notes:?}"
        );
        check_mesh(name, &out);
    }
}

/// With twelve layers (2.65 cm) the pinched blob's finer rebuild fails, its
/// layers not fitting 0.03 m cells: the first mesh is built again and
/// written, the same bytes as with `--keep-start-cell`, and the run says so.
#[test]
fn a_finer_rebuild_that_fails_keeps_the_first_mesh() {
    let tmp = scratch("blob_pinch.png");
    let twelve = ["--layers", "12", "--first-height", "0.00067"];
    let (rebuilt, kept) = (tmp.path().join("rebuilt"), tmp.path().join("kept"));
    for (out, extra) in [(&rebuilt, &[][..]), (&kept, &["--keep-start-cell"][..])] {
        let mut args = twelve.to_vec();
        args.extend_from_slice(extra);
        let done = mesh_pinched_blob(out, &args);
        assert!(
            done.status.success(),
            "{}",
            String::from_utf8_lossy(&done.stderr)
        );
    }
    let vtu = |dir: &Path| std::fs::read(dir.join("mesh.vtu")).unwrap();
    assert!(
        vtu(&rebuilt) == vtu(&kept),
        "the kept mesh differs from the first"
    );
    let report = report_of(&rebuilt);
    assert_eq!(report["stages"]["start_cell_px"], 12.0);
    let notes = warnings(&report);
    assert!(
        notes.iter().any(|w| w.contains(
            "rebuilt from 3.000e-2 m cells, which failed (option `boundary_layer`: the layers"
        ) && w.ends_with("; the first mesh is kept")),
        "{notes:?}"
    );
}

/// With `--keep-start-cell` the pinched blob keeps its 0.06 m starting
/// cells and their two highly skew faces: the run warns where, and
/// report.json says what checkMesh then prints; with
/// `--require-solver-checks` too the run refuses the mesh (exit 3, one
/// line) and writes nothing, not even its directory. The case file's
/// `finer_on_failed_checks = false` does the same.
#[test]
fn a_mesh_checkmesh_would_fail_is_warned_about_or_refused() {
    let name = "blob_pinch.png";
    let tmp = scratch(name);
    let run = |out: &Path, extra: &[&str]| {
        let mut args = vec!["--keep-start-cell"];
        args.extend_from_slice(&TWO_LAYERS);
        args.extend_from_slice(extra);
        mesh_pinched_blob(out, &args)
    };
    let written = tmp.path().join("written");
    let done = run(&written, &[]);
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let report = report_of(&written);
    let foam = &report["solver_checks"]["openfoam"];
    assert!(foam["skewness_max"].as_f64().unwrap() > 4.0, "{foam}");
    assert!(foam["highly_skew_faces"].as_u64().unwrap() >= 1, "{foam}");
    assert!(
        warnings(&report)
            .iter()
            .any(|w| w.contains("OpenFOAM skewness above 4") && w.contains("checkMesh fails")),
        "{:?}",
        warnings(&report)
    );
    checkmesh_fails_as_predicted(&written, foam);

    let refused = tmp.path().join("refused");
    let done = run(&refused, &["--require-solver-checks"]);
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(3), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(
        stderr.starts_with("archmesh: error: the mesh fails the solvers' own checks (checkMesh: "),
        "{stderr}"
    );
    assert!(!refused.exists(), "the refused run left {refused:?}");

    // The case file's key refuses it alike.
    let case = tmp.path().join("case.toml");
    let toml = format!(
        "image = {:?}\npixel_size = 0.005\n[mesh]\ncell_size = 0.06\nrefine_levels = 2\nfiner_on_failed_checks = false\n[boundary_layer]\nfirst_height = 0.002\nlayers = 2\ngrowth = 1.2\n[output]\nrequire_solver_checks = true\n",
        image(name)
    );
    std::fs::write(&case, toml).unwrap();
    let from_case = tmp.path().join("from_case");
    let done = Command::new(env!("CARGO_BIN_EXE_archmesh"))
        .args(["mesh", case.to_str().unwrap(), "--quiet", "--out"])
        .arg(&from_case)
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(3), "{stderr}");
    assert!(!from_case.exists(), "the refused case left {from_case:?}");
}

/// Where OpenFOAM is loaded: checkMesh fails the mesh on its skewness, with
/// the maximum and count report.json gave.
fn checkmesh_fails_as_predicted(out: &Path, foam: &serde_json::Value) {
    let Some((_, log)) = checkmesh_log("the pinched blob", out) else {
        return;
    };
    assert!(!log.contains("Mesh OK."), "{log}");
    let (theirs, printed_to) = checkmesh_figure(&log, "***Max skewness = ", out);
    let ours = foam["skewness_max"].as_f64().unwrap();
    assert!(
        (ours - theirs).abs() <= 1e-8 * theirs + printed_to,
        "{ours} against checkMesh's {theirs}"
    );
    let before = &log[..log
        .find(" highly skew faces")
        .expect("a count of skew faces")];
    let count: u64 = before.split_whitespace().last().unwrap().parse().unwrap();
    assert_eq!(Some(count), foam["highly_skew_faces"].as_u64(), "{log}");
}
