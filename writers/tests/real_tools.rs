//! Runs OpenFOAM's own tools on what we write, when they are on PATH:
//! `checkMesh` on our polyMesh (ASCII, and binary with the same figures),
//! and `fluentMeshToFoam` + `checkMesh` on our
//! ASCII Fluent file. Without them the test prints "SKIPPED: checkMesh not
//! found", unless ARCHMESH_REQUIRE_TOOLS=1, when it fails instead.
//!
//! Debian's package puts the binaries in /usr/bin, but they abort ("Could not
//! find mandatory etc entry") unless OpenFOAM's bashrc was sourced, so the
//! tools count as available only when `WM_PROJECT_DIR` is set too.
mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

/// Extrusion thickness used for both routes, metres.
const DZ: f64 = 0.05;

fn on_path(tool: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(tool))
        .find(|p| p.is_file())
}

fn run(cmd: &mut Command) -> String {
    let out = cmd.output().expect("tool starts");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{cmd:?} failed:\n{text}");
    text
}

/// Runs checkMesh on `case` and asserts a good 2D mesh of `n_cells` cells.
fn check_mesh(case: &Path, n_cells: usize) -> String {
    let log = run(Command::new("checkMesh").arg("-case").arg(case));
    assert!(log.contains("Mesh OK."), "checkMesh on {case:?}:\n{log}");
    assert!(
        log.contains("Mesh has 2 solution (non-empty) directions (1 1 0)"),
        "{log}"
    );
    let cells = log
        .lines()
        .find_map(|l| l.trim().strip_prefix("cells:"))
        .map(|v| v.trim().parse::<usize>().expect("cell count"));
    assert_eq!(cells, Some(n_cells), "{log}");
    log
}

/// checkMesh's figures from its mesh statistics on: counts, bounding box,
/// aspect ratio, areas, volumes, non-orthogonality, skewness (the lines
/// naming the case or the time left out).
fn mesh_figures(log: &str) -> Vec<&str> {
    log.lines()
        .skip_while(|l| !l.contains("Mesh stats"))
        .filter(|l| l.chars().any(|c| c.is_ascii_digit()))
        .filter(|l| !l.contains("Time") && !l.contains("time") && !l.contains("Case"))
        .collect()
}

fn check_case(tag: &str, m: &archmesh_writers::Mesh2d) {
    let scratch = common::scratch_dir(tag);
    let dir = scratch.path();
    common::write_all(m, dir, DZ);
    let n = m.cells.len();
    let log = check_mesh(&dir.join("openfoam"), n);
    // The binary encoding of the same polyMesh: OpenFOAM must read the
    // same mesh from it, to the last digit of every figure checkMesh prints.
    let binary = dir.join("openfoam_binary");
    let fm = m.validate().expect("test mesh is valid");
    common::write_foam_case(&fm, &binary, DZ, archmesh_writers::foam::FoamFormat::Binary);
    let binary_log = check_mesh(&binary, n);
    let figures = mesh_figures(&log);
    assert!(figures.len() >= 10, "checkMesh printed its figures:\n{log}");
    assert_eq!(mesh_figures(&binary_log), figures);
    for p in &m.patches {
        assert!(
            log.contains(&format!("    {}", p.name)),
            "patch {}: {log}",
            p.name
        );
    }
    // fluentMeshToFoam route, in a case of its own.
    let scratch = dir.join("from_fluent");
    std::fs::create_dir_all(scratch.join("system")).expect("mkdir");
    for (rel, text) in archmesh_writers::foam::system_files() {
        std::fs::write(scratch.join(rel), text).expect("system file");
    }
    run(Command::new("fluentMeshToFoam")
        .arg("-2D")
        .arg(DZ.to_string())
        .arg(dir.join("mesh.msh"))
        .arg("-case")
        .arg(&scratch));
    check_mesh(&scratch, n);
    let boundary = std::fs::read_to_string(scratch.join("constant/polyMesh/boundary"))
        .expect("fluentMeshToFoam wrote boundary");
    for p in &m.patches {
        assert!(
            boundary.contains(&p.name),
            "patch {} lost: {boundary}",
            p.name
        );
    }
}

/// The two-quad mesh's left cell alone: no internal face, so `neighbour`
/// is an empty list (in binary, its length and no parentheses).
fn one_quad() -> archmesh_writers::Mesh2d {
    let mut m = common::two_quads();
    m.points.truncate(5);
    m.points.remove(2);
    m.cells = vec![[0, 1, 3, 2]];
    m.cell_zone = vec![0];
    let e = |a, b, patch| archmesh_writers::BoundaryEdge {
        nodes: [a, b],
        patch,
    };
    m.boundary = vec![e(0, 1, 0), e(3, 2, 0), e(2, 0, 1), e(1, 3, 2)];
    m.cell_fields[0].values = vec![1.0];
    m
}

#[test]
fn openfoam_accepts_our_meshes() {
    let missing = if on_path("checkMesh").is_none() || on_path("fluentMeshToFoam").is_none() {
        Some("SKIPPED: checkMesh not found")
    } else if std::env::var_os("WM_PROJECT_DIR").is_none() {
        Some("SKIPPED: checkMesh not found (on PATH, but OpenFOAM's bashrc not sourced: WM_PROJECT_DIR unset)")
    } else {
        None
    };
    if let Some(why) = missing {
        let required = std::env::var("ARCHMESH_REQUIRE_TOOLS").is_ok_and(|v| v == "1");
        assert!(!required, "ARCHMESH_REQUIRE_TOOLS=1 but {why}");
        println!("{why}");
        return;
    }
    check_case("one_quad", &one_quad());
    check_case("two_quads", &common::two_quads());
    check_case("grid", &common::jittered_grid());
}
