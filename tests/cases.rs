//! The committed case drawings mesh validly and keep their sharp corners.
use archmesh::field::{load_field, FieldOptions};
use archmesh::pipeline::{mesh_field, CoreOptions};
use glam::DVec2;
use std::path::Path;

fn mesh_case(name: &str, pixel_size: f64) -> (archmesh::mesh::QuadMesh, f64) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("cases")
        .join(name)
        .join("drawing.png");
    let (field, _) = load_field(
        &path,
        &FieldOptions {
            pixel_size,
            ..Default::default()
        },
    )
    .expect("drawing loads");
    let opts = CoreOptions {
        check_every_stage: true,
        ..Default::default()
    };
    let (mesh, _, report) = mesh_field(field, &opts, &mut ()).expect("meshes");
    let wall_cell = report.start_cell_px * pixel_size / 3f64.powi(report.refine.levels as i32);
    (mesh, wall_cell)
}

/// Distance from `corner` to the nearest wall point of the mesh.
fn nearest_wall_point(mesh: &archmesh::mesh::QuadMesh, corner: DVec2) -> f64 {
    mesh.points
        .iter()
        .zip(&mesh.tags)
        .filter(|(_, t)| t.wall)
        .map(|(p, _)| p.distance(corner))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn reichstag_corners_are_sharp() {
    let (mesh, wall_cell) = mesh_case("reichstag", 0.1);
    mesh.sanity_check().expect("valid");
    // Tower tops and the step down to the roof (cases/DIMENSIONS.md).
    let corners = [
        (10.0, 28.0),
        (30.0, 28.0),
        (30.0, 23.5),
        (127.0, 23.5),
        (127.0, 28.0),
        (147.0, 28.0),
        (54.5, 26.5),
        (102.5, 26.5),
    ];
    for (x, y) in corners {
        let d = nearest_wall_point(&mesh, DVec2::new(x, y));
        assert!(
            d <= wall_cell,
            "corner ({x}, {y}) reproduced within {d:.3} m, wall cell {wall_cell:.3} m"
        );
    }
}

#[test]
fn occupant_meshes_validly() {
    let (mesh, _) = mesh_case("occupant", 0.005);
    let s = mesh.sanity_check().expect("valid");
    assert_eq!(
        s.boundary_loops, 1,
        "the person stands on the floor: one loop"
    );
}
