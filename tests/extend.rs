//! Extension to the ambient domain: the grading by hand, a block extended
//! to COST 732 extents with every new cell a rectangle, the ground kept
//! whole, refusals, and random shapes staying valid.
mod common;

use archmesh::extend::{
    capped, capped_len, extend, grading, ExtendOptions, Extent, MAX_BLOCK_ASPECT,
};
use archmesh::mesh::Side;
use archmesh::patches::{assign, PatchOptions};
use archmesh::pipeline::{mesh_field, CoreOptions};
use proptest::prelude::*;

#[test]
fn grading_reaches_the_distance_with_a_ratio_under_the_cap() {
    // first 1 m, 10 m, r ≤ 1.2: (1.2ⁿ − 1)/0.2 ≥ 10 first holds at n = 7
    // (1.2⁶ = 2.986 < 3 ≤ 1.2⁷ = 3.583), so 7 layers with r < 1.2.
    let (d, first, r) = grading(1.0, 10.0, 1.2);
    assert_eq!(d.len(), 7);
    assert_eq!(first, 1.0);
    assert!(r > 1.0 && r < 1.2, "r = {r}");
    assert_eq!(*d.last().unwrap(), 10.0);
    approx::assert_relative_eq!(d[0], 1.0, max_relative = 1e-12);
    // Consecutive thicknesses keep the ratio r.
    let t: Vec<f64> = std::iter::once(d[0])
        .chain(d.windows(2).map(|w| w[1] - w[0]))
        .collect();
    for w in t.windows(2) {
        approx::assert_relative_eq!(w[1] / w[0], r, max_relative = 1e-6);
    }
    // Shorter than n first layers: n equal layers.
    let (d, first, r) = grading(1.0, 1.5, 1.2);
    assert_eq!((d.len(), r), (2, 1.0));
    approx::assert_relative_eq!(first, 0.75);
}

/// Consecutive thicknesses of cumulative offsets.
fn thicknesses(d: &[f64]) -> Vec<f64> {
    std::iter::once(d[0])
        .chain(d.windows(2).map(|w| w[1] - w[0]))
        .collect()
}

#[test]
fn capped_layers_stop_growing_and_still_end_at_the_distance() {
    // first 1 m to 100 m: 15 layers at r < 1.2, the last ones over 10 m.
    let (d, _, r) = grading(1.0, 100.0, 1.2);
    assert!(d.windows(2).any(|w| w[1] - w[0] > 10.0));
    for cap in [10.0, 7.3, 4.0] {
        let (c, at) = capped(d.clone(), cap, 1.2);
        assert_eq!(at, Some(cap));
        assert_eq!(*c.last().unwrap(), 100.0);
        let t = thicknesses(&c);
        // A graded head kept as it was, then equal layers, none over the
        // cap, and no neighbours more than 1.2 apart, the join included.
        let head = (0..d.len()).take_while(|&k| c[k] == d[k]).count();
        assert!(head > 0 && head < c.len(), "{t:?}");
        for h in &t {
            assert!(*h <= cap * (1.0 + 1e-12), "{cap}: {t:?}");
        }
        for w in t[head..].windows(2) {
            approx::assert_relative_eq!(w[0], w[1], max_relative = 1e-9);
        }
        for w in t.windows(2) {
            let ratio = w[1].max(w[0]) / w[1].min(w[0]);
            assert!(ratio <= 1.2 * (1.0 + 1e-12), "{cap}: {t:?}");
        }
        // The equal layers are as few as reach the rest under the cap.
        let rest = 100.0 - d[head - 1];
        assert_eq!(c.len() - head, (rest / cap).ceil() as usize, "{cap}: {t:?}");
        assert!(r < 1.2);
    }
    // A cap just under the last graded layer: equal layers of about half
    // of it would follow a layer twice their size; graded layers are given
    // up until the join is within 1.2.
    let last = *thicknesses(&d).last().unwrap();
    let (c, _) = capped(d.clone(), 0.99 * last, 1.2);
    let t = thicknesses(&c);
    for w in t.windows(2) {
        assert!(w[0] / w[1] <= 1.2 * (1.0 + 1e-12), "{t:?}");
    }
    // A cap no layer reaches changes nothing.
    assert_eq!(capped(d.clone(), 1e3, 1.2), (d.clone(), None));
    // The count is what capping lists, counted without listing it.
    for cap in [1e3, 10.0, 7.3, 4.0, 0.99 * last] {
        let n = capped(d.clone(), cap, 1.2).0.len();
        assert_eq!(capped_len(&d, cap, 1.2), n as f64, "{cap}");
    }
}

/// An absurd extent is refused by its count, never listed: 1e308 m (and
/// 1e15 m) once asked for more layers than memory holds (a capacity
/// overflow, then an allocation abort), and "1e308H" for infinitely many.
#[test]
fn absurd_extents_are_refused_before_any_layer_is_listed() {
    let core = block_core();
    for (extent, needle) in [
        (Extent::Metres(1e308), "layers, more than 10000"),
        (Extent::Metres(1e15), "layers, more than 10000"),
        (Extent::Heights(1e308), "more metres than a number holds"),
    ] {
        let opts = ExtendOptions {
            upstream: extent,
            ..ExtendOptions::default()
        };
        let err = extend(&core, &opts, &[Side::Bottom])
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("option `extension.upstream`: "), "{err}");
        assert!(err.contains(needle), "{extent:?}: {err}");
    }
    let (d, _, _) = grading(1.0, 1e308, 1.2);
    assert!(capped_len(&d, 500.0, 1.2) > 1e300);
}

/// The block's cells against the thinnest frame row they continue: a
/// graded block out to 15H made cells of 1149 times their row's height at
/// a 0.1 m Reichstag, past checkMesh's limit of 1000. Here 3 km
/// downstream of a 40 m drawing, so that the cap must bite.
#[test]
fn block_cells_stay_within_the_aspect_cap() {
    let core = block_core();
    let opts = ExtendOptions {
        downstream: Extent::Metres(3000.0),
        ..ExtendOptions::default()
    };
    let (mesh, report) = extend(&core, &opts, &[Side::Bottom]).expect("extended");
    mesh.sanity_check().expect("valid");
    assert!(
        report.sides.iter().any(|s| s.capped_at.is_some()),
        "{report:?}"
    );
    assert_added_within_cap(core.quads.len(), &mesh);
}

/// Every quad from `first` on (the blocks' rectangles) is at most
/// `MAX_BLOCK_ASPECT` times longer than wide.
fn assert_added_within_cap(first: usize, mesh: &archmesh::mesh::QuadMesh) {
    for q in first..mesh.quads.len() {
        let p = mesh.corners(q);
        let (a, b) = (p[0].distance(p[1]), p[1].distance(p[2]));
        let aspect = a.max(b) / a.min(b);
        assert!(
            aspect <= MAX_BLOCK_ASPECT * (1.0 + 1e-9),
            "quad {q} {p:?}: {aspect}"
        );
    }
}

/// Corner blocks too: a ground's 0.1 mm first layers carried up the
/// inlet cap the upstream block's columns at 5 cm, and the block above,
/// graded out to 15H, met them in the corner with rows 30 m high. Each
/// side is now capped at 500 times the thinnest layer of the sides it
/// shares a corner with. And an extension past `max_cells` is refused
/// before its blocks are built.
#[test]
fn corner_blocks_stay_within_the_aspect_cap_and_max_cells_holds() {
    use archmesh::layers::{add_layers, LayerOptions};
    let core = block_core();
    let opts = LayerOptions {
        first_height: Some(1e-4),
        layers: 3,
        frame_walls: Side::Bottom.bit(),
        ..Default::default()
    };
    let layered = add_layers(&core, 1e-4, &opts).expect("layers fit").mesh;
    let ext = ExtendOptions {
        upstream: Extent::Heights(2.0),
        downstream: Extent::Heights(2.0),
        above: Extent::Heights(15.0),
        ..ExtendOptions::default()
    };
    let (mesh, report) = extend(&layered, &ext, &[Side::Bottom]).expect("extended");
    mesh.sanity_check().expect("valid");
    let top = report.sides.iter().find(|s| s.side == Side::Top).unwrap();
    assert!(top.capped_at.is_some(), "{report:?}");
    assert_added_within_cap(layered.quads.len(), &mesh);
    let small = ExtendOptions {
        max_cells: (mesh.quads.len() - 1) as u64,
        ..ext.clone()
    };
    let err = extend(&layered, &small, &[Side::Bottom])
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with(&format!(
            "option `max_cells`: the extension would take the mesh to {} cells",
            mesh.quads.len()
        )),
        "{err}"
    );
    // An extent 0.4 mm beyond the frame (1H from the block, 12 m, against
    // an 11.9996 m margin) would be a sliver 2,193 times longer than wide.
    let sliver = ExtendOptions {
        upstream: Extent::Heights(1.0),
        ..ext
    };
    let err = extend(&layered, &sliver, &[Side::Bottom])
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with("option `extension.upstream`: reaches 3.92"),
        "{err}"
    );
    assert!(err.contains("set it to 0, or to at least"), "{err}");
}

fn block_core() -> archmesh::mesh::QuadMesh {
    let field = common::block_with_dome(400, 200);
    mesh_field(field, &CoreOptions::default(), &mut ())
        .expect("core")
        .0
}

#[test]
fn a_block_reaches_the_cost732_extents_with_rectangles() {
    let core = block_core();
    let (mesh, report) =
        extend(&core, &ExtendOptions::default(), &[Side::Bottom]).expect("extended");
    mesh.sanity_check().expect("valid");
    // The block (0.3–0.7 of 40 m wide, dome top at 0.6 of 20 m): H = 12 m.
    let h = report.building_height.expect("H");
    approx::assert_relative_eq!(h, 12.0, max_relative = 0.01);
    let walls: Vec<_> = core
        .points
        .iter()
        .zip(&core.tags)
        .filter(|(_, t)| t.wall)
        .map(|(p, _)| *p)
        .collect();
    let left = walls.iter().map(|p| p.x).fold(f64::MAX, f64::min);
    let right = walls.iter().map(|p| p.x).fold(f64::MIN, f64::max);
    let top = walls.iter().map(|p| p.y).fold(f64::MIN, f64::max);
    let d = report.domain;
    approx::assert_relative_eq!(d[0], left - 5.0 * h, max_relative = 1e-9);
    approx::assert_relative_eq!(d[2], right + 15.0 * h, max_relative = 1e-9);
    approx::assert_relative_eq!(d[3], top + 5.0 * h, max_relative = 1e-9);
    assert_eq!(d[1], 0.0, "the ground is not extended");
    for s in &report.sides {
        assert!(s.ratio <= 1.2, "{s:?}");
    }
    // Every added cell is an axis-aligned rectangle.
    for q in core.quads.len()..mesh.quads.len() {
        let p = mesh.corners(q);
        for k in 0..4 {
            let e = p[(k + 1) % 4] - p[k];
            assert!(e.x == 0.0 || e.y == 0.0, "quad {q} edge {k} {e:?}");
        }
    }
    assert_eq!(report.cells_added, mesh.quads.len() - core.quads.len());
    // The lists hold (about) no spare room: grown block by block, they had
    // up to twice what they held until the files were written. (An
    // allocator may round a shrunk list up a little: 1/16 is allowed.)
    let snug = |cap: usize, len: usize| cap <= len + len / 16;
    assert!(snug(mesh.points.capacity(), mesh.points.len()));
    assert!(snug(mesh.tags.capacity(), mesh.tags.len()));
    assert!(snug(mesh.quads.capacity(), mesh.quads.len()));
}

#[test]
fn the_extended_frame_keeps_its_patches_and_the_ground_runs_through() {
    let core = block_core();
    let (mesh, report) =
        extend(&core, &ExtendOptions::default(), &[Side::Bottom]).expect("extended");
    let ground_length = |m: &archmesh::mesh::QuadMesh| {
        let a = assign(m, &PatchOptions::default(), None);
        let ground = a
            .patches
            .iter()
            .position(|p| p.name == "ground")
            .expect("ground") as u32;
        a.edges
            .iter()
            .zip(&a.patch_of)
            .filter(|(_, &p)| p == ground)
            .map(|(e, _)| m.points[e[0] as usize].distance(m.points[e[1] as usize]))
            .sum::<f64>()
    };
    // The ground continues under both side blocks: it grows by exactly
    // the upstream and downstream extensions.
    let added = report.frame[0] - report.domain[0] + report.domain[2] - report.frame[2];
    approx::assert_relative_eq!(
        ground_length(&mesh),
        ground_length(&core) + added,
        max_relative = 1e-9
    );
    let a = assign(&mesh, &PatchOptions::default(), None);
    assert_eq!(a.edges.len(), a.patch_of.len());
    let inlet = a.patches.iter().position(|p| p.name == "inlet").unwrap() as u32;
    for (e, &p) in a.edges.iter().zip(&a.patch_of) {
        if p == inlet {
            assert_eq!(mesh.points[e[0] as usize].x, report.domain[0]);
        }
    }
}

#[test]
fn refusals_name_what_to_change() {
    let core = block_core();
    let below = ExtendOptions {
        below: Extent::Metres(10.0),
        ..Default::default()
    };
    let err = extend(&core, &below, &[Side::Bottom]).expect_err("ground");
    assert!(err.to_string().contains("extension.below"), "{err}");
    let ratio = ExtendOptions {
        max_ratio: 0.9,
        ..Default::default()
    };
    let err = extend(&core, &ratio, &[]).expect_err("ratio");
    assert!(err.to_string().contains("max_ratio"), "{err}");
    // A solid touching the left side: that side cannot be extended.
    let field = common::field_from_shape(200, 100, |x, y| x < 30.0 && y < 40.0);
    let (touching, _, _) = mesh_field(field, &CoreOptions::default(), &mut ()).expect("core");
    let err = extend(&touching, &ExtendOptions::default(), &[Side::Bottom]).expect_err("touch");
    assert!(err.to_string().contains("Left side"), "{err}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, ..ProptestConfig::default() })]
    #[test]
    fn extension_keeps_random_shapes_valid(x in 40.0..120.0f64, y in 20.0..80.0f64, r in 8.0..20.0f64, up in 0.0..8.0f64, down in 0.0..20.0f64) {
        let field = common::field_from_shape(160, 120, |px, py| (px - x).powi(2) + (py - y).powi(2) <= r * r);
        let (core, _, _) = mesh_field(field, &CoreOptions::default(), &mut ()).expect("core");
        let opts = ExtendOptions {
            upstream: Extent::Heights(up),
            downstream: Extent::Heights(down),
            ..Default::default()
        };
        let (mesh, report) = extend(&core, &opts, &[Side::Bottom]).map_err(|e| TestCaseError::fail(e.to_string()))?;
        mesh.sanity_check().map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(report.domain[0] <= 0.0 && report.domain[2] >= 16.0);
        for s in &report.sides {
            prop_assert!(s.ratio <= 1.2 + 1e-12);
        }
    }
}
