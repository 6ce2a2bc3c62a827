//! Boundary layers: heights by hand, a layered block checked against its
//! target, refusals, and random shapes staying valid.
mod common;

use archmesh::field::Field;
use archmesh::layers::{add_layers, first_height_of, layer_heights, LayerOptions, Layered};
use archmesh::pipeline::{mesh_field, CoreOptions};
use archmesh::ArchmeshError;
use proptest::prelude::*;

/// The core of `field` with `layers` layers from `first` metres, growth 1.2.
fn layered(field: Field, first: f64, layers: u32) -> Result<Layered, ArchmeshError> {
    let (core, _, _) = mesh_field(field, &CoreOptions::default(), &mut ()).expect("core");
    let opts = LayerOptions {
        first_height: Some(first),
        layers,
        growth: 1.2,
        ..Default::default()
    };
    add_layers(&core, first, &opts)
}

/// The core on starting cells of `cell_size` metres refined `levels` times
/// at the walls (the skyline benchmark refines twice).
fn core_on_cells(
    field: Field,
    cell_size: f64,
    levels: u32,
) -> (archmesh::mesh::QuadMesh, archmesh::pipeline::CoreReport) {
    let core_opts = CoreOptions {
        level: archmesh::level::LevelOptions {
            cell_size: Some(cell_size),
            ..Default::default()
        },
        refine: archmesh::refine::RefineOptions {
            levels,
            ..Default::default()
        },
        ..Default::default()
    };
    let (core, _, report) = mesh_field(field, &core_opts, &mut ()).expect("core");
    (core, report)
}

/// Core and layers as the skyline benchmark builds them (`core_on_cells`,
/// two levels), then 5 layers from `first` metres with growth 1.2. The
/// core's report comes back too.
fn layered_on_cells(
    field: Field,
    cell_size: f64,
    first: f64,
) -> (Layered, archmesh::pipeline::CoreReport) {
    let (core, report) = core_on_cells(field, cell_size, 2);
    let opts = LayerOptions {
        first_height: Some(first),
        layers: 5,
        growth: 1.2,
        ..Default::default()
    };
    let l = add_layers(&core, first, &opts).expect("layers fit");
    l.mesh.sanity_check().expect("valid");
    (l, report)
}

#[test]
fn layer_heights_are_a_geometric_series() {
    // h1 = 1 mm, r = 1.2: tops at 1, 2.2, 3.64, 5.368 mm (sum of 1, 1.2, 1.44, 1.728).
    let h = layer_heights(1e-3, 1.2, 4);
    for (got, want) in h.iter().zip([1e-3, 2.2e-3, 3.64e-3, 5.368e-3]) {
        approx::assert_relative_eq!(*got, want, max_relative = 1e-12);
    }
}

#[test]
fn a_squeezed_stack_keeps_its_first_layer() {
    use archmesh::pillow::squeezed;
    // Tops at 1, 2.2, 3.64 (h1 = 1, r = 1.2). At 80 % the stack is 2.912
    // high: the first layer stays 1 and the other two grow by g with
    // 1 + g + g² = 2.912, g = (√(1 + 4 · 1.912) − 1) / 2 = 0.970 36.
    let d = layer_heights(1.0, 1.2, 3);
    let s = squeezed(&d, 0.8);
    let g = ((1.0f64 + 4.0 * 1.912).sqrt() - 1.0) / 2.0;
    for (got, want) in s.iter().zip([1.0, 1.0 + g, 2.912]) {
        approx::assert_relative_eq!(*got, want, max_relative = 1e-9);
    }
    // At 50 % (1.82 high) the other two would get less than half a first
    // layer each: all three scale alike.
    for (got, want) in squeezed(&d, 0.5).iter().zip([0.5, 1.1, 1.82]) {
        approx::assert_relative_eq!(*got, want, max_relative = 1e-12);
    }
    // Uncompressed, or a single layer: as given.
    assert_eq!(squeezed(&d, 1.0), d);
    assert_eq!(squeezed(&[2.0], 0.5), vec![1.0]);
}

#[test]
fn a_block_gets_its_first_height_on_the_straight_walls() {
    let field = common::block_with_dome(400, 200);
    let l = layered(field, 0.004, 4).expect("layers fit");
    l.mesh.sanity_check().expect("valid");
    let heights: Vec<f64> = l
        .first_layer
        .iter()
        .map(|&(q, e)| first_height_of(&l.mesh, q, e))
        .collect();
    let within = heights
        .iter()
        .filter(|h| ((**h - 0.004) / 0.004).abs() <= 0.05)
        .count();
    assert!(
        within as f64 >= 0.95 * heights.len() as f64,
        "{within} of {}",
        heights.len()
    );
    assert!(l.first_layer.iter().all(|&(q, _)| l.layer[q as usize] == 1));
    assert_eq!(l.result.cells, l.layer.iter().filter(|&&k| k > 0).count());
    // One cell per layer on every wall face, but in a concave corner's
    // block, where layer k holds 2(N − k) + 1 cells: the counts never grow
    // outwards.
    let per_layer: Vec<usize> = (1..=4)
        .map(|k| l.layer.iter().filter(|&&x| x == k).count())
        .collect();
    assert!(per_layer.windows(2).all(|w| w[0] >= w[1]), "{per_layer:?}");
    assert!(per_layer[3] > 0);
}

/// A roof whose corner lies on a starting cell's side: dual contouring
/// cuts the corner (one wall point just inside the roof, one on the wall
/// below it), and the dual quad beside the cut is nearly straight at the
/// roof's point. The clean-up layer used to halve itself there to a
/// sliver, which the templates split into rows a hundredth of a cell high,
/// and the boundary layer had to be squeezed to 2 % of its first height
/// over the roof. Now every wall face keeps the target first height.
#[test]
fn a_cut_roof_corner_keeps_the_first_height() {
    // 0.1 m pixels: a 0.6 m wide, 1.1 m high block whose right wall lies
    // on a side of the 0.4 m starting cells (x = 2.8 m) and whose roof is
    // on a side of the 0.1 m cells two levels down.
    let field = common::field_from_shape(64, 40, |x, y| (22.0..28.0).contains(&x) && y < 11.0);
    let first = 1e-3;
    let (l, report) = layered_on_cells(field, 0.4, first);
    assert_eq!(report.level.cell_px, 4.0);
    assert_eq!(
        report.untangle.straight_corners_spared, 1,
        "{:?}",
        report.untangle
    );
    let worst = l
        .first_layer
        .iter()
        .map(|&(q, e)| first_height_of(&l.mesh, q, e))
        .fold(f64::INFINITY, f64::min);
    assert!(worst >= 0.95 * first, "thinnest first layer {worst:.3e} m");
}

/// A block on 2.8 px starting cells (a window of the random skyline of
/// seed 2 at 2.8 m): at its rounded roof corners the clean-up layer had
/// been halved, its first refined row was thinner than the stack (on the
/// full skyline 0.013 m under a 0.052 m stack), and the stack was
/// compressed up front to 0.8 of that row: a quarter of the first height
/// here (0.24). The core now makes room for the whole stack (the band
/// within three stack heights moves out with it), and every first-layer
/// face keeps its height.
#[test]
fn rounded_roof_corners_keep_the_first_height() {
    // 0.1 m pixels: the block spans x = 0.3–2.0 m, its roof at 2.2 m.
    let field = common::field_from_shape(28, 40, |x, y| (3.0..20.0).contains(&x) && y < 22.0);
    let cell = 0.28;
    let first = 0.0025 * cell;
    let (l, report) = layered_on_cells(field, cell, first);
    assert!(
        (report.start_cell_px - 2.8).abs() < 1e-9,
        "{}",
        report.start_cell_px
    );
    let (worst, at) = l
        .first_layer
        .iter()
        .map(|&(q, e)| (first_height_of(&l.mesh, q, e), l.mesh.points[e[0] as usize]))
        .fold((f64::INFINITY, glam::DVec2::ZERO), |a, b| {
            if b.0 < a.0 {
                b
            } else {
                a
            }
        });
    assert!(
        worst >= 0.95 * first,
        "thinnest first layer {:.3} of the target at ({:.3}, {:.3}) m",
        worst / first,
        at.x,
        at.y
    );
    assert_eq!(l.result.compressed_points, 0, "{:?}", l.result);
}

/// A blob of ellipses (centre x, centre y, semi-axes, angle) in image
/// pixels, rows from the top, as scripts/blob_sweep.py draws them on 400 ×
/// 500 pixels (each pixel judged at its index); 0.1 m pixels here.
fn blob_field(ellipses: &[(f64, f64, f64, f64, f64)]) -> Field {
    let (w, h) = (400, 500);
    common::field_from_shape(w, h, |x, y| {
        let (col, row) = (x.floor(), (h - 1) as f64 - y.floor());
        ellipses.iter().any(|&(cx, cy, a, b, t)| {
            let (dx, dy) = (col - cx, row - cy);
            let u = dx * t.cos() + dy * t.sin();
            let v = -dx * t.sin() + dy * t.cos();
            (u / a).powi(2) + (v / b).powi(2) <= 1.0
        })
    })
}

/// The blob sweep's layers on starting cells of `cell` metres refined
/// `levels` times (archmesh limits refinement so that these stacks fit:
/// the levels it chose for the run): `layers` from the occupant's first
/// height (2.0 mm on 5 mm pixels, so 0.040 m on 0.1 m pixels), growth 1.2.
fn layered_blob(field: Field, cell: f64, levels: u32, layers: u32) -> Layered {
    layered_blob_from(field, cell, levels, layers, 0.040047)
}

/// [`layered_blob`] from a first height of `first` metres.
fn layered_blob_from(field: Field, cell: f64, levels: u32, layers: u32, first: f64) -> Layered {
    let (core, _) = core_on_cells(field, cell, levels);
    let opts = LayerOptions {
        first_height: Some(first),
        layers,
        growth: 1.2,
        ..Default::default()
    };
    let l = add_layers(&core, first, &opts).expect("layers fit");
    l.mesh.sanity_check().expect("valid");
    l
}

/// Overlapping ellipses (the random blob of seed 6) with five layers on
/// 6 px starting cells: a layer cell beside a concave corner's block went
/// poor, and the compression read its wall edge's ends, the block's own
/// points, as wall points: the index ran past the core's points and
/// archmesh panicked. Those ends now stand for the corner.
#[test]
fn a_poor_cell_beside_a_corner_block_compresses_the_corners_stack() {
    let l = layered_blob(
        blob_field(&[
            (174.923, 215.957, 39.342, 59.372, 1.9879),
            (227.892, 205.790, 59.195, 16.149, 0.1625),
            (256.031, 122.313, 78.620, 51.350, 2.4668),
            (127.693, 173.934, 70.241, 31.625, 1.9712),
        ]),
        0.6,
        0,
        5,
    );
    assert!(l.result.compressed_points > 0, "{:?}", l.result);
}

/// An acute solid spike where two ellipses meet (the random blob of seed
/// 24, its tip turning the wall by more than 120°) with two layers on 12 px
/// cells refined once: the tip's mitre was capped at 2, so its stack stood
/// short of its neighbours' and the layer faces beside it were highly skew
/// (4.24 by `checkMesh`). The mitre is now exact up to 4 (a turn of 151°).
#[test]
fn layers_round_an_acute_spike_without_highly_skew_faces() {
    let l = layered_blob(
        blob_field(&[
            (184.828, 269.432, 47.916, 38.211, 1.7897),
            (259.859, 142.472, 63.261, 51.018, 2.2373),
            (185.588, 365.168, 17.012, 50.147, 1.8914),
            (126.580, 206.424, 39.588, 18.802, 2.0188),
        ]),
        1.2,
        1,
        2,
    );
    assert_no_highly_skew_faces(&l.mesh, "blob of seed 24");
}

/// A sharper solid spike where two ellipses meet (the random blob of seed
/// 35, its tip turning the wall by about 140°) with two layers on 12 px
/// cells refined once: the exact mitre alone left the kites either side of
/// the tip's stack as wide as the wall edges there, 6.6 stack heights, and
/// the face between them highly skew (4.30 by `checkMesh`). The wall
/// points beside the tip now slide to it, and its stack and theirs make a
/// fan.
#[test]
fn the_wall_points_beside_a_sharp_spike_slide_to_its_tip() {
    let l = layered_blob(
        blob_field(&[
            (193.359, 363.102, 76.544, 14.839, 0.0028),
            (192.526, 356.165, 67.686, 55.218, 2.5539),
            (146.041, 374.535, 38.264, 10.051, 0.1371),
        ]),
        1.2,
        1,
        2,
    );
    assert!(l.result.tip_points_slid >= 2, "{:?}", l.result);
    assert!(l.result.fan_tips >= 1, "{:?}", l.result);
    assert_no_highly_skew_faces(&l.mesh, "blob of seed 35");
}

/// A solid spike turning the wall by about 130° (the random blob of seed
/// 111) with five layers on 12 px cells: with the tip's neighbours slid to
/// 1.5 stack heights, the thin inner layers' faces at the tip were still
/// highly skew (4.62 by `checkMesh`).
#[test]
fn five_layers_at_a_spike_tip_have_its_neighbours_beside_it() {
    let l = layered_blob(
        blob_field(&[
            (147.089, 251.551, 57.778, 48.379, 0.3431),
            (247.615, 371.874, 31.052, 19.876, 1.0627),
            (234.467, 140.544, 42.041, 29.887, 2.9495),
            (168.868, 278.331, 63.130, 13.893, 2.6861),
        ]),
        1.2,
        0,
        5,
    );
    assert!(l.result.fan_tips >= 1, "{:?}", l.result);
    assert_no_highly_skew_faces(&l.mesh, "blob of seed 111");
}

/// Twelve layers sized for y+ = 1 (0.67 mm on 5 mm pixels) round a solid
/// spike (the random blob of seed 130) on 12 px cells. With the tip's
/// neighbours beside it but the tip's stack mitred, it stands 2.4 times as
/// high as theirs, the kites' centres lie far inside their faces, and the
/// thin layers' faces at the tip were highly skew (4.78 by `checkMesh`);
/// without the mitre the three stacks make a fan.
#[test]
fn many_thin_layers_round_a_spike_tip_as_a_fan() {
    let l = layered_blob_from(
        blob_field(&[
            (132.485, 199.545, 41.459, 47.666, 1.4339),
            (121.517, 251.752, 61.479, 10.023, 1.3075),
            (241.681, 301.563, 26.338, 57.833, 1.5071),
            (196.635, 208.575, 65.962, 49.942, 0.1366),
            (190.025, 278.522, 69.322, 29.002, 0.5259),
        ]),
        1.2,
        0,
        12,
        0.013349,
    );
    assert!(l.result.fan_tips >= 1, "{:?}", l.result);
    assert_no_highly_skew_faces(&l.mesh, "blob of seed 130, 12 layers");
}

/// The tip of a narrow fluid wedge between two ellipses (the random blob
/// of seed 18) with two layers on 6 px cells: the mitred stack left the
/// two layer cells at the tip as kites, and the face between them was
/// highly skew (4.34 by `checkMesh`, 4.27 with the exact mitre alone).
/// Wedges of 70° or less now get a corner block of parallelograms.
#[test]
fn a_narrow_fluid_wedge_gets_a_corner_block_without_highly_skew_faces() {
    let l = layered_blob(
        blob_field(&[
            (234.786, 193.014, 20.377, 58.489, 1.7716),
            (223.091, 269.987, 45.898, 16.120, 0.9852),
            (237.793, 355.921, 72.759, 57.416, 0.0798),
            (238.086, 294.876, 55.637, 41.881, 0.3967),
            (220.187, 324.644, 15.481, 56.052, 0.4104),
            (180.113, 263.182, 54.537, 37.471, 1.2181),
        ]),
        0.6,
        0,
        2,
    );
    assert_no_highly_skew_faces(&l.mesh, "blob of seed 18");
}

/// A fluid wedge of about 73° between two ellipses (the random blob of
/// seed 31) with five layers on 6 px cells: the mitred column at its tip
/// left faces between the two walls' layer cells that `checkMesh` found
/// highly skew (4.82). Wedges of 80° or less now get a corner block.
#[test]
fn a_wedge_of_73_degrees_gets_a_corner_block_without_highly_skew_faces() {
    let l = layered_blob(
        blob_field(&[
            (130.829, 294.910, 45.715, 43.871, 0.1246),
            (128.194, 165.898, 78.614, 25.108, 1.8544),
            (277.413, 303.322, 28.652, 31.220, 0.3259),
            (165.577, 198.579, 16.256, 52.123, 2.8177),
            (202.816, 285.206, 53.696, 43.060, 3.1240),
        ]),
        0.6,
        0,
        5,
    );
    assert_no_highly_skew_faces(&l.mesh, "blob of seed 31");
}

/// A roof 7 px wide on 3.3 px starting cells (a window of the random
/// skyline of seed 12 at 3.3 m, scripts/skyline_sweep.py): the
/// untangling's hill climb, serving a poor quad at the roof's corner,
/// lowered the clean-up layer's points over the roof from 0.48 to 0.023 px
/// (flat quads, but square-cornered, which its corner sines do not mind),
/// and the templates split that sliver into core cells a 1,700th of a
/// starting cell high. (The boundary layer over the roof, compressed up
/// front to fit them, had 3 % of its first height; on the full skyline
/// `checkMesh` failed with an aspect ratio of 1,913.) The climb now keeps
/// a layer point at half its height at least: the thinnest core cell there
/// is a 320th of a starting cell, and the first layer keeps its height.
#[test]
fn the_hill_climb_keeps_the_cleanup_layer_over_a_narrow_roof() {
    // 0.1 m pixels: the block spans x = 3.9–4.6 m, its roof at 5.6 m.
    let field = || common::field_from_shape(66, 80, |x, y| (39.0..46.0).contains(&x) && y < 56.0);
    let cell = 0.33;
    let (core, report) = core_on_cells(field(), cell, 2);
    assert!(
        (report.start_cell_px - 3.3).abs() < 1e-9,
        "{}",
        report.start_cell_px
    );
    // Over the roof a pixel or more from its corners (the bilinear field
    // rounds those), in the refined clean-up layer.
    let over_roof_middle = |c: glam::DVec2| (4.0..4.5).contains(&c.x) && (5.6..5.8).contains(&c.y);
    let thinnest_core = (0..core.quads.len())
        .filter(|&q| over_roof_middle(core.corners(q).iter().sum::<glam::DVec2>() / 4.0))
        .map(|q| {
            let p = core.corners(q);
            let area = 0.5 * (p[2] - p[0]).perp_dot(p[3] - p[1]);
            let longest = (0..4)
                .map(|k| p[k].distance(p[(k + 1) % 4]))
                .fold(0.0, f64::max);
            area / longest
        })
        .fold(f64::INFINITY, f64::min);
    assert!(
        thinnest_core >= cell / 600.0,
        "thinnest core cell over the roof: 1/{:.0} of a starting cell",
        cell / thinnest_core
    );
    let first = 0.0025 * cell;
    let (l, _) = layered_on_cells(field(), cell, first);
    let roof: Vec<f64> = l
        .first_layer
        .iter()
        .filter(|(_, e)| {
            let mid = 0.5 * (l.mesh.points[e[0] as usize] + l.mesh.points[e[1] as usize]);
            over_roof_middle(mid + glam::DVec2::new(0.0, 1e-3))
        })
        .map(|&(q, e)| first_height_of(&l.mesh, q, e))
        .collect();
    assert!(roof.len() >= 8, "{} roof faces", roof.len());
    let worst = roof.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(
        worst >= 0.95 * first,
        "thinnest first layer on the roof {:.3} of the target",
        worst / first
    );
}

/// OpenFOAM's face skewness (`checkMesh`'s "highly skew faces" above 4)
/// of every interior edge of a 2D mesh extruded one cell thick: the
/// distance from the face centre to where the line between the two cell
/// centres crosses the face, over the larger of a fifth of that line and
/// the face's reach in that direction. Cell centres are the quads' area
/// centroids, face centres the edges' midpoints. (The runs report it over
/// every face, checked against `checkMesh`, as `solver_checks`; this reads
/// a mesh that has not been handed to the writers.)
fn worst_openfoam_skewness(mesh: &archmesh::mesh::QuadMesh) -> (f64, glam::DVec2) {
    use glam::DVec2;
    use std::collections::HashMap;
    let centroid = |q: usize| archmesh::solver_checks::area_centroid(mesh.corners(q));
    let mut owner: HashMap<(u32, u32), usize> = HashMap::new();
    let mut worst = (0.0, DVec2::ZERO);
    for q in 0..mesh.quads.len() {
        let n = mesh.quads[q];
        for k in 0..4 {
            let (a, b) = (n[k], n[(k + 1) % 4]);
            let Some(other) = owner.remove(&(b, a)) else {
                owner.insert((a, b), q);
                continue;
            };
            let (pa, pb) = (mesh.points[a as usize], mesh.points[b as usize]);
            let (own, nei) = (centroid(other), centroid(q));
            let (fc, d) = (0.5 * (pa + pb), nei - own);
            let normal = (pb - pa).perp();
            let cpf = fc - own;
            let sv = cpf - normal.dot(cpf) / normal.dot(d) * d;
            let dir = sv.normalize_or_zero();
            let reach = [pa, pb]
                .iter()
                .map(|p| dir.dot(*p - fc).abs())
                .fold(0.2 * d.length(), f64::max);
            let skew = sv.length() / reach;
            if skew > worst.0 {
                worst = (skew, fc);
            }
        }
    }
    worst
}

/// A pixel-aligned block on 2 px starting cells: the bilinear field
/// rounds its corners, the QEF put each corner off that contour while the
/// refined wall points beside it were projected onto it, and the spike
/// this left gave the layers wrapped round it faces OpenFOAM finds highly
/// skew (5.07 here, at the roof's left corner). The corners are now
/// projected too when that far off (0.93).
#[test]
fn layers_round_a_pixel_corner_without_highly_skew_faces() {
    // 0.1 m pixels: the roof's corners at x = 3.1 and 4.7 m lie half way
    // across a 0.2 m starting cell, the roof (1.8 m) on a cell side, the
    // right frame 1.3 m beyond the block.
    let field = common::field_from_shape(60, 40, |x, y| (31.0..47.0).contains(&x) && y < 18.0);
    let (l, report) = layered_on_cells(field, 0.2, 5e-4);
    assert_eq!(report.level.cell_px, 2.0);
    assert_no_highly_skew_faces(&l.mesh, "2 px cells");
}

/// `checkMesh`'s limit for highly skew faces, 4, on `mesh`.
fn assert_no_highly_skew_faces(mesh: &archmesh::mesh::QuadMesh, what: &str) {
    let (skew, at) = worst_openfoam_skewness(mesh);
    assert!(
        skew < 4.0,
        "{what}: face skewness {skew:.2} at ({:.3}, {:.3}) m",
        at.x,
        at.y
    );
}

/// Pixel-aligned blocks on 2.4 and 1.6 px starting cells, refined to wall
/// edges (0.27 and 0.18 px) shorter than the 0.29 px by which the bilinear
/// field rounds a pixel corner: the projection's search, half a wall edge
/// long, stopped short of that rounding for some points while others
/// reached it, and the notch left gave the layers faces OpenFOAM finds
/// highly skew (4.76 and 4.87 here, as on the random skylines these
/// windows come from). The search now reaches 0.75 px at least.
#[test]
fn layers_round_pixel_corners_on_fine_wall_edges_without_highly_skew_faces() {
    // (starting cell px, field width and height, block's left and right
    // x, roof y), 0.1 m pixels: windows of random skylines (seeds 39 and
    // 36 of scripts/skyline_sweep.py).
    let blocks = [
        (2.4, 36, 36, 6.0, 21.0, 14.0),
        (1.6, 40, 64, 5.0, 23.0, 48.0),
    ];
    for (cell_px, w, h, x0, x1, top) in blocks {
        let field = common::field_from_shape(w, h, |x, y| (x0..x1).contains(&x) && y < top);
        let cell = cell_px * 0.1;
        let (l, report) = layered_on_cells(field, cell, 0.0025 * cell);
        assert!(
            (report.start_cell_px - cell_px).abs() < 1e-9,
            "{}",
            report.start_cell_px
        );
        assert_no_highly_skew_faces(&l.mesh, &format!("{cell_px} px cells, {w}x{h}"));
        // Square corners are no spikes: no wall point moves to them.
        assert_eq!(l.result.tip_points_slid, 0, "{cell_px} px cells");
    }
}

/// With `frame_walls` the ground takes the layers too: every ground face
/// under a first-layer cell of the target height, the block's feet turned
/// into concave corners, and the ground's stack carried up the side
/// frames at the layer heights (where the extension continues it).
#[test]
fn the_ground_takes_layers_when_asked() {
    use archmesh::mesh::Side;
    let field = common::block_with_dome(400, 200);
    let (core, _, _) = mesh_field(field, &CoreOptions::default(), &mut ()).expect("core");
    let opts = |frame_walls: u8| LayerOptions {
        first_height: Some(0.004),
        layers: 4,
        growth: 1.2,
        frame_walls,
        ..Default::default()
    };
    let on_ground = |l: &Layered| -> Vec<(u32, u32)> {
        l.mesh
            .boundary_edges()
            .iter()
            .filter(|e| {
                e.nodes
                    .iter()
                    .all(|&v| l.mesh.tags[v as usize].on_side(Side::Bottom))
            })
            .map(|e| (e.quad, l.layer[e.quad as usize]))
            .collect()
    };
    let plain = add_layers(&core, 0.004, &opts(0)).expect("layers fit");
    // By default only the solids' stacks at the block's two feet lie on
    // the ground (they slide along it), one face per layer.
    let by_default = on_ground(&plain);
    assert_eq!(
        by_default.iter().filter(|&&(_, k)| k > 0).count(),
        2 * 4,
        "{by_default:?}"
    );
    let l = add_layers(&core, 0.004, &opts(Side::Bottom.bit())).expect("layers fit");
    l.mesh.sanity_check().expect("valid");
    let ground = on_ground(&l);
    assert!(!ground.is_empty());
    assert!(
        ground.iter().all(|&(_, k)| k == 1),
        "every ground face under layer 1"
    );
    // Their first heights are the target (a foot's block cells too).
    let heights: Vec<f64> = l
        .first_layer
        .iter()
        .filter(|(q, _)| ground.iter().any(|(g, _)| g == q))
        .map(|&(q, e)| first_height_of(&l.mesh, q, e))
        .collect();
    assert_eq!(heights.len(), ground.len());
    for h in &heights {
        approx::assert_relative_eq!(*h, 0.004, max_relative = 1e-6);
    }
    // The ground's stack at each bottom corner slides up the side frame:
    // the side's points below the stack top are at the layer tops.
    let tops = layer_heights(0.004, 1.2, 4);
    for side in [Side::Left, Side::Right] {
        let mut low: Vec<f64> = l
            .mesh
            .points
            .iter()
            .zip(&l.mesh.tags)
            .filter(|(p, t)| t.on_side(side) && p.y > 0.0 && p.y < 0.05)
            .map(|(p, _)| p.y)
            .collect();
        low.sort_by(f64::total_cmp);
        assert_eq!(low.len(), 4, "{side:?}: {low:?}");
        for (got, want) in low.iter().zip(&tops) {
            approx::assert_relative_eq!(*got, *want, max_relative = 1e-9);
        }
    }
    // Layers on the ground add its faces' stacks and the feet's blocks.
    assert!(l.result.cells >= plain.result.cells + 4 * ground.len() - 8 * 4);
}

#[test]
fn a_square_concave_corner_gets_a_block_of_square_cells() {
    // An L-shaped solid at 0.1 m per pixel: the ground slab below y = 4 m
    // and a tower left of x = 4 m; their square concave corner at (4, 4) m.
    let field = common::field_from_shape(160, 120, |x, y| y < 40.0 || (x < 40.0 && y < 100.0));
    let l = layered(field, 0.004, 4).expect("layers fit");
    l.mesh.sanity_check().expect("valid");
    // Layer tops at 4, 8.8, 14.56, 21.47 mm: the block reaches 21.5 mm
    // along both walls, and its 16 cells (and the columns beside it) are
    // square to the walls.
    let corner = glam::DVec2::new(4.0, 4.0);
    let near: Vec<usize> = (0..l.mesh.quads.len())
        .filter(|&q| l.layer[q] > 0)
        .filter(|&q| {
            let c = l.mesh.corners(q);
            (0.25 * (c[0] + c[1] + c[2] + c[3])).distance(corner) < 0.03
        })
        .collect();
    assert!(near.len() >= 16, "{} layer cells at the corner", near.len());
    for &q in &near {
        let skew = archmesh::quality::quad_quality(l.mesh.corners(q)).skew_angle;
        assert!((skew - 90.0).abs() < 5.0, "cell {q}: skew {skew}");
    }
    // Every first-layer cell there is one layer high.
    for &(q, e) in l
        .first_layer
        .iter()
        .filter(|(q, _)| near.contains(&(*q as usize)))
    {
        approx::assert_relative_eq!(first_height_of(&l.mesh, q, e), 0.004, max_relative = 1e-6);
    }
}

#[test]
fn cells_beside_moderate_corners_stay_near_square() {
    // A gable: a slab below y = 2 m and a roof rising at 30° from x = 4 m
    // to a ridge at x = 8 m and down to x = 12 m, so the wall turns by 30°
    // (concave) at the eaves and 60° (convex) at the ridge.
    let slope = 30f64.to_radians().tan();
    let field = common::field_from_shape(160, 100, move |x, y| {
        let roof = if (40.0..=120.0).contains(&x) {
            (x - 40.0).min(120.0 - x) * slope
        } else {
            0.0
        };
        y < 20.0 + roof
    });
    let l = layered(field, 0.004, 3).expect("layers fit");
    l.mesh.sanity_check().expect("valid");
    let layer_cells: Vec<usize> = (0..l.mesh.quads.len())
        .filter(|&q| l.layer[q] > 0)
        .collect();
    let near_square = layer_cells
        .iter()
        .filter(|&&q| {
            let skew = archmesh::quality::quad_quality(l.mesh.corners(q)).skew_angle;
            (skew - 90.0).abs() <= 10.0
        })
        .count();
    // The ridge comes out of the pixels as a short flat between two 50°
    // turns, with 25° turns next to them: the cells between a 50° turn and
    // a 25° one have no straight neighbour to lean against and stay 19°
    // off. Everything else is within 10°.
    let worst = layer_cells
        .iter()
        .map(|&q| (archmesh::quality::quad_quality(l.mesh.corners(q)).skew_angle - 90.0).abs())
        .fold(0.0, f64::max);
    assert!(
        near_square as f64 >= 0.99 * layer_cells.len() as f64 && worst < 20.0,
        "{near_square} of {} within 10°, worst {worst}°",
        layer_cells.len()
    );
}

#[test]
fn a_stack_too_thick_for_the_mesh_is_refused() {
    let field = common::block_with_dome(400, 200);
    let err = layered(field, 1.0, 10).err().expect("refused");
    assert!(err.to_string().contains("do not fit"), "{err}");
}

#[test]
fn bad_layer_options_name_the_key() {
    for (o, key) in [
        (
            LayerOptions {
                first_height: Some(-1.0),
                ..Default::default()
            },
            "first_height",
        ),
        (
            LayerOptions {
                first_height: Some(f64::NAN),
                ..Default::default()
            },
            "first_height",
        ),
        (
            LayerOptions {
                first_height: Some(0.01),
                layers: 0,
                ..Default::default()
            },
            "layers",
        ),
        (
            LayerOptions {
                first_height: Some(0.01),
                layers: 100_000,
                ..Default::default()
            },
            "layers",
        ),
        (
            LayerOptions {
                first_height: Some(0.01),
                growth: 0.5,
                ..Default::default()
            },
            "growth",
        ),
    ] {
        let err = archmesh::layers::check(&o).expect_err("refused");
        assert!(err.to_string().contains(key), "{err}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    #[test]
    fn layers_keep_random_shapes_valid(x in 20.0..140.0f64, y in 20.0..100.0f64, r in 8.0..25.0f64, layers in 1u32..6) {
        let field = common::field_from_shape(160, 120, |px, py| (px - x).powi(2) + (py - y).powi(2) <= r * r || py < 10.0);
        let (core, _, _) = mesh_field(field, &CoreOptions::default(), &mut ()).expect("core");
        let first = 0.002;
        let opts = LayerOptions { first_height: Some(first), layers, ..Default::default() };
        match add_layers(&core, first, &opts) {
            Ok(l) => {
                l.mesh.sanity_check().map_err(|e| TestCaseError::fail(e.to_string()))?;
                prop_assert!(l.result.cells > 0);
                // The maps handed on are the layered mesh's own.
                let maps = l.maps.as_ref().expect("the insertion's maps");
                let fresh = archmesh::topology::Topology::new(&l.mesh);
                prop_assert!(maps.ring.edges().eq(fresh.ring.edges()));
                prop_assert_eq!(&maps.ring.prev, &fresh.ring.prev);
                for v in 0..l.mesh.points.len() as u32 {
                    prop_assert_eq!(maps.around.of(v), fresh.around.of(v));
                }
            }
            Err(archmesh::ArchmeshError::Option { .. }) => {}
            Err(e) => prop_assert!(false, "unexpected: {e}"),
        }
    }
}

/// `relax_free` finds the points that can move from the free points'
/// neighbourhood, `relax` by passes over the whole mesh: on a layered blob
/// whose points are frozen but for a few patches of jittered core points,
/// the two move every point to the same bits, with the same looks and moves.
#[test]
fn relaxing_the_free_points_alone_moves_them_as_the_whole_mesh_pass_does() {
    use archmesh::smooth::{relax, relax_free, SmoothOptions};
    use archmesh::topology::{points_within_rings, Topology};
    let l = layered_blob(
        blob_field(&[
            (174.923, 215.957, 39.342, 59.372, 1.9879),
            (227.892, 205.790, 59.195, 16.149, 0.1625),
        ]),
        0.6,
        0,
        5,
    );
    let mut mesh = l.mesh;
    let topo = Topology::new(&mesh);
    // Patches around every 97th point, two rings wide, jittered a tenth
    // of a cell: work for the smoother in a mesh otherwise frozen.
    let seeds: Vec<u32> = (0..mesh.points.len() as u32).step_by(97).collect();
    let free = points_within_rings(&mesh, &topo.around, &seeds, 2);
    let frozen: Vec<bool> = free
        .iter()
        .enumerate()
        .map(|(v, &f)| !f || topo.ring.is_boundary(v as u32))
        .collect();
    for (v, p) in mesh.points.iter_mut().enumerate() {
        if !frozen[v] {
            let k = v as f64;
            *p += glam::DVec2::new((k * 0.37).sin(), (k * 0.73).cos()) * 0.01;
        }
    }
    let opts = SmoothOptions {
        iterations: 6,
        converged_step: 0.003,
        ..Default::default()
    };
    let (mut whole, mut part) = (mesh.clone(), mesh);
    let a = relax(&mut whole, &topo, None, &frozen, &opts);
    let b = relax_free(&mut part, &topo, &frozen, &opts);
    assert!(a.moves_accepted > 100, "{a:?}");
    assert_eq!(
        (a.looks, a.moves_accepted, a.moves_rejected),
        (b.looks, b.moves_accepted, b.moves_rejected)
    );
    let bits = |m: &archmesh::mesh::QuadMesh| -> Vec<[u64; 2]> {
        m.points
            .iter()
            .map(|p| [p.x.to_bits(), p.y.to_bits()])
            .collect()
    };
    assert!(bits(&whole) == bits(&part), "the same points, to the bit");
    whole.sanity_check().expect("valid");
}
