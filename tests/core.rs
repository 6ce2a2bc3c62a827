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

#[test]
fn contour_normals_follow_a_slanted_edge() {
    // Solid below the line y = 40 + x/4 (slope 1:4), anti-aliased by coverage.
    let field = common::field_from_shape(120, 100, |x, y| y < 40.0 + x / 4.0);
    let exact = glam::DVec2::new(-1.0, 4.0).normalize();
    let on_edge = field.crossing(glam::DVec2::new(60.0, 50.0), glam::DVec2::new(60.0, 60.0));
    let chord = field.contour_normal(on_edge, 3.0).expect("normal");
    let angle = |n: glam::DVec2| n.dot(exact).clamp(-1.0, 1.0).acos().to_degrees();
    // With 4×4 supersampling the contour itself is good to about 1/16 px.
    assert!(angle(chord) < 1.0, "fitted normal off by {}°", angle(chord));
    // The reason it exists: the image gradient is worse on such an edge.
    let gradient = field.normal(on_edge).expect("gradient");
    assert!(
        angle(chord) <= angle(gradient),
        "chord {}° vs gradient {}°",
        angle(chord),
        angle(gradient)
    );
}

/// A block 3 px from the left frame: the fluid strip between them is
/// thinner than any coarse starting cell.
fn block_near_the_frame() -> archmesh::field::Field {
    common::field_from_shape(256, 128, |x, y| (3.0..60.0).contains(&x) && y <= 40.0)
}

/// Area of the quads whose centroid lies in the strip x < 0.3 m, y < 4 m.
fn strip_area(mesh: &archmesh::mesh::QuadMesh) -> f64 {
    (0..mesh.quads.len())
        .map(|q| mesh.corners(q))
        .filter(|c| {
            let mid = (c[0] + c[1] + c[2] + c[3]) * 0.25;
            mid.x < 0.3 && mid.y < 4.0
        })
        .map(|c| (0..4).map(|k| c[k].perp_dot(c[(k + 1) % 4])).sum::<f64>() * 0.5)
        .sum()
}

#[test]
fn the_starting_level_keeps_a_strip_of_fluid_between_the_frame_and_a_wall() {
    let (mesh, _, report) = mesh_field(block_near_the_frame(), &opts(), &mut ()).expect("meshes");
    mesh.sanity_check().expect("valid");
    let strip = strip_area(&mesh);
    assert!(
        (strip - 1.2).abs() < 0.1,
        "the 0.3 × 4 m strip is meshed: {strip} m² at a {} px start",
        report.level.cell_px
    );
    assert!(report.level.topology_preserved, "{:?}", report.level);
}

#[test]
fn a_forced_level_that_loses_the_strip_says_where() {
    let mut o = opts();
    o.level.cell_size = Some(1.6);
    let (_, _, report) = mesh_field(block_near_the_frame(), &o, &mut ()).expect("meshes");
    let warning = report
        .warnings
        .iter()
        .find(|w| w.contains("between the image frame and a wall"))
        .unwrap_or_else(|| panic!("no warning in {:?}", report.warnings));
    assert!(warning.contains("near (0.8, 0) m"), "{warning}");
    assert!(!report.level.topology_preserved);
}
