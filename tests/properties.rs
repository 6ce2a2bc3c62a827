//! Property test: random blob drawings mesh into valid conforming all-quad
//! meshes, and the invariants hold after every stage (the pipeline runs
//! `sanity_check_topology` after each intermediate stage and the strict
//! `sanity_check` at the end when `check_every_stage` is on).
mod common;

use archmesh::pipeline::{mesh_field, CoreOptions};
use proptest::prelude::*;

/// A random set of discs and boxes, some touching the frame.
#[derive(Debug, Clone)]
enum Blob {
    Disc { x: f64, y: f64, r: f64 },
    Box { x: f64, y: f64, w: f64, h: f64 },
}

fn blob() -> impl Strategy<Value = Blob> {
    prop_oneof![
        (10.0..150.0f64, 0.0..110.0f64, 6.0..30.0f64).prop_map(|(x, y, r)| Blob::Disc { x, y, r }),
        (0.0..150.0f64, 0.0..100.0f64, 8.0..50.0f64, 8.0..40.0f64)
            .prop_map(|(x, y, w, h)| Blob::Box { x, y, w, h }),
    ]
}

fn inside(b: &Blob, px: f64, py: f64) -> bool {
    match *b {
        Blob::Disc { x, y, r } => (px - x).powi(2) + (py - y).powi(2) <= r * r,
        Blob::Box { x, y, w, h } => px >= x && px <= x + w && py >= y && py <= y + h,
    }
}

proptest! {
    // 40 cases per run; PROPTEST_CASES explores more (e.g. 1000 before a release).
    #![proptest_config(ProptestConfig { cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(40), ..ProptestConfig::default() })]
    #[test]
    fn random_blobs_mesh_validly(blobs in prop::collection::vec(blob(), 1..5), levels in 0u32..3) {
        let field = common::field_from_shape(160, 120, |x, y| blobs.iter().any(|b| inside(b, x, y)));
        let mut opts = CoreOptions { check_every_stage: true, ..Default::default() };
        opts.refine.levels = levels;
        match mesh_field(field, &opts, &mut ()) {
            Ok((mesh, _, _)) => {
                let s = mesh.sanity_check().map_err(|e| TestCaseError::fail(e.to_string()))?;
                prop_assert!(s.quads > 0);
                prop_assert!(s.boundary_loops >= 1);
                prop_assert!(mesh.area() > 0.0);
            }
            // The only acceptable refusal: no fluid left to mesh.
            Err(archmesh::ArchmeshError::Geometry(_)) => {}
            Err(e) => prop_assert!(false, "unexpected error: {e}"),
        }
    }
}
