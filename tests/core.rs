mod common;

use archmesh::pipeline::{mesh_field, CoreOptions};

fn opts() -> CoreOptions {
    CoreOptions {
        check_every_stage: true,
        ..Default::default()
    }
}

#[test]
fn block_with_dome_meshes_validly() {
    let field = common::block_with_dome(400, 200);
    let (mesh, _, report) = mesh_field(field, &opts(), &mut ()).expect("meshes");
    let s = mesh.sanity_check().expect("valid");
    assert!(s.quads > 100, "{s:?}");
    assert_eq!(
        s.boundary_loops, 1,
        "one loop: frame plus the building standing on it"
    );
    eprintln!(
        "{s:?} cell {} levels {:?}",
        report.level.cell_px, report.refine
    );
}

#[test]
fn circle_in_the_middle_gives_two_loops() {
    let field = common::field_from_shape(300, 200, |x, y| {
        (x - 150.0).powi(2) + (y - 100.0).powi(2) < 40.0f64.powi(2)
    });
    let (mesh, _, _) = mesh_field(field, &opts(), &mut ()).expect("meshes");
    let s = mesh.sanity_check().expect("valid");
    assert_eq!(s.boundary_loops, 2);
}

#[test]
fn all_fluid_image_meshes() {
    let field = common::field_from_shape(64, 48, |_, _| false);
    let (mesh, _, _) = mesh_field(field, &opts(), &mut ()).expect("meshes");
    let s = mesh.sanity_check().expect("valid");
    assert_eq!(s.boundary_loops, 1);
    let area = mesh.area();
    approx::assert_relative_eq!(area, 6.4 * 4.8, max_relative = 1e-9);
}
