//! The refinement's tests: its templates, its edge index and the parallel
//! step against the serial one.

use super::edges::{key, packed_key, SplitEdges};
use super::*;
use crate::mesh::unit_grid;
use proptest::prelude::*;

#[test]
fn split_edges_count_uses_find_each_edge_and_know_its_owner() {
    let k = packed_key;
    // Edge 2–7 used by quads 8 and 3, 0–1 by 4, 5–7 by a quad left
    // whole, 7–9 by 6 and 1; in no order.
    let edges = SplitEdges::new(
        10,
        vec![
            (k(7, 2), 8),
            (k(1, 0), 4),
            (k(9, 7), 6),
            (k(2, 7), 3),
            (k(5, 7), u32::MAX),
            (k(7, 9), 1),
        ],
    );
    assert_eq!(edges.first.len(), 11);
    let entry = |a, b| edges.find(key(a, b));
    let uses = |a, b| entry(a, b).map(|e| edges.uses[e]);
    let owner = |a, b| entry(a, b).map(|e| edges.owner[e]);
    assert_eq!(uses(2, 7), Some(2));
    assert_eq!(uses(7, 2), Some(2));
    assert_eq!(uses(0, 1), Some(1));
    assert_eq!(uses(7, 5), Some(1));
    assert_eq!(uses(9, 7), Some(2));
    assert_eq!(uses(2, 9), None);
    assert_eq!(uses(0, 2), None);
    assert_eq!(owner(7, 2), Some(3));
    assert_eq!(owner(0, 1), Some(4));
    assert_eq!(owner(5, 7), Some(u32::MAX));
    assert_eq!(owner(9, 7), Some(1));
    assert_eq!(edges.other.len(), 4);
}

#[test]
fn every_pattern_conforms_and_keeps_the_area() {
    // Marks on an L-shaped staircase give 1-, 2-adjacent-, 3- and 4-mark quads.
    let m = unit_grid(4, |i, j| (i <= 2 && j <= 1) || (i <= 1 && j <= 2));
    let mut marks: Vec<bool> = m.tags.iter().map(|t| t.wall).collect();
    let added = close_marks(&m, &mut marks);
    assert_eq!(added, 0, "no diagonal pattern, so closure adds nothing");
    let (r, refined) = refine_once(m, &marks);
    assert!(refined > 0);
    r.sanity_check().expect("conforming, convex");
    approx::assert_relative_eq!(r.area(), 16.0, max_relative = 1e-12);
}

#[test]
fn three_marks_give_eight_quads() {
    let mut m = unit_grid(1, |_, _| false);
    // The quad is [0, 1, 3, 2]: points 0, 1, 3 are its v0, v1, v2.
    let marks = vec![true, true, false, true];
    assert_eq!(pattern(&m.quads[0], &marks), Pattern::Three(0));
    m.tags.iter_mut().for_each(|t| t.frame = 1);
    let (r, _) = refine_once(m, &marks);
    assert_eq!(r.quads.len(), 8);
    r.sanity_check().expect("valid");
    approx::assert_relative_eq!(r.area(), 1.0, max_relative = 1e-12);
}

#[test]
fn diagonal_marks_are_closed() {
    let m = unit_grid(1, |_, _| false);
    let mut marks = vec![true, false, false, true]; // v0 and v2 of the quad (points 0 and 3)
    assert_eq!(pattern(&m.quads[0], &marks), Pattern::Open);
    assert_eq!(close_marks(&m, &mut marks), 2);
    assert_eq!(pattern(&m.quads[0], &marks), Pattern::All);
}

/// A (n × n) unit grid with each point moved by up to a quarter cell
/// (so that no two computed positions agree by accident) and the given
/// wall tags.
fn jittered_grid(n: usize, wall: &[bool], jitter: &[(f64, f64)]) -> QuadMesh {
    let mut m = unit_grid(n, |i, j| wall[j * (n + 1) + i]);
    for (p, &(dx, dy)) in m.points.iter_mut().zip(jitter) {
        *p += DVec2::new(dx, dy);
    }
    m
}

fn same_mesh(a: &QuadMesh, b: &QuadMesh) -> Result<(), TestCaseError> {
    let bits = |m: &QuadMesh| -> Vec<[u64; 2]> {
        m.points
            .iter()
            .map(|p| [p.x.to_bits(), p.y.to_bits()])
            .collect()
    };
    prop_assert_eq!(bits(a), bits(b));
    prop_assert_eq!(&a.tags, &b.tags);
    prop_assert_eq!(&a.quads, &b.quads);
    Ok(())
}

/// Grids up to 9 × 9 with their wall tags, jitter and raw marks.
fn grids() -> impl Strategy<Value = (QuadMesh, Vec<bool>)> {
    (1usize..10).prop_flat_map(|n| {
        let points = (n + 1) * (n + 1);
        (
            Just(n),
            proptest::collection::vec(proptest::bool::weighted(0.2), points),
            proptest::collection::vec((-0.25f64..0.25, -0.25f64..0.25), points),
            proptest::collection::vec(proptest::bool::weighted(0.3), points),
        )
            .prop_map(|(n, wall, jitter, marks)| (jittered_grid(n, &wall, &jitter), marks))
    })
}

proptest! {
    /// Two levels of the parallel refinement give the serial one's
    /// mesh bit for bit: the same points in the same order, tags and quads.
    #[test]
    fn refinement_is_the_serial_one((mesh, _) in grids()) {
        let (mut par, mut ser) = (mesh.clone(), mesh);
        for _ in 0..2 {
            let mut marks = band_marks(&par, 0);
            close_marks(&par, &mut marks);
            let (next, refined) = refine_once(par, &marks);
            let (expected, expected_refined) = serial::refine_once(&ser, &marks);
            same_mesh(&next, &expected)?;
            prop_assert_eq!(refined, expected_refined);
            (par, ser) = (next, expected);
        }
    }

    /// So do raw marks, with no closure: quads left whole with two
    /// diagonal marks beside refined ones, at every thread count.
    #[test]
    fn refinement_of_raw_marks_is_the_serial_one((mesh, marks) in grids()) {
        let (expected, expected_refined) = serial::refine_once(&mesh, &marks);
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let (got, refined) = pool.install(|| refine_once(mesh.clone(), &marks));
            same_mesh(&got, &expected)?;
            prop_assert_eq!(refined, expected_refined);
        }
    }
}

#[test]
fn blocks_split_a_large_mesh_as_the_serial_order_does() {
    // More quads than two blocks, a wall band crossing block ends.
    let n = 300;
    let m = unit_grid(n, |i, j| (i * 7 + j * 3) % 29 == 0 || j == 150);
    assert!(m.quads.len() > 2 * BLOCK);
    let mut marks = band_marks(&m, 0);
    close_marks(&m, &mut marks);
    let (expected, _) = serial::refine_once(&m, &marks);
    let (got, refined) = refine_once(m, &marks);
    assert!(refined > 1000);
    assert_eq!(got.quads, expected.quads);
    assert_eq!(got.tags, expected.tags);
    assert_eq!(got.points, expected.points);
}

/// A frame side in `frame_walls` is refined as a wall is: its quads get
/// the 3×3 template and the row above them the 2-mark transition.
#[test]
fn a_frame_wall_side_is_refined_like_a_wall() {
    use crate::mesh::Side;
    let mut m = unit_grid(4, |_, _| false);
    for (p, t) in m.points.iter().zip(m.tags.iter_mut()) {
        let on = |s: Side, yes: bool| if yes { s.bit() } else { 0 };
        t.frame = on(Side::Left, p.x == 0.0)
            | on(Side::Right, p.x == 4.0)
            | on(Side::Bottom, p.y == 0.0)
            | on(Side::Top, p.y == 4.0);
    }
    let (plain, res) = refine(m.clone(), 1, 0);
    assert_eq!(res.refined_per_level, vec![0]);
    assert_eq!(plain.quads.len(), 16);
    let (r, res) = refine(m, 1, Side::Bottom.bit());
    r.sanity_check().expect("conforming, convex");
    approx::assert_relative_eq!(r.area(), 16.0, max_relative = 1e-12);
    // 4 quads on the ground × 9, 4 above them × 7 (two adjacent marks),
    // the 8 others whole.
    assert_eq!(r.quads.len(), 4 * 9 + 4 * 7 + 8, "{res:?}");
    // The ground's new points are on the ground's side.
    let ground: Vec<_> = r
        .points
        .iter()
        .zip(&r.tags)
        .filter(|(p, _)| p.y == 0.0)
        .collect();
    assert_eq!(ground.len(), 13);
    assert!(ground.iter().all(|(_, t)| t.on_side(Side::Bottom)));
}

/// The refined-band marks and what bridging adds to them, on a 10 × 10 grid
/// whose wall points are `wall(i, j)`.
fn bridged_marks(wall: impl Fn(usize, usize) -> bool) -> (QuadMesh, Vec<bool>, Vec<bool>, usize) {
    let m = unit_grid(10, wall);
    let mut marks = band_marks(&m, 0);
    close_marks(&m, &mut marks);
    let before = marks.clone();
    let (_, bridged) = close_and_bridge(&m, &mut marks);
    (m, before, marks, bridged)
}

/// Walls on columns 0 and `gap` of a 10 × 10 grid: the bands mark columns
/// 0–1 and gap−1 – gap.
fn gap_walls(gap: usize) -> impl Fn(usize, usize) -> bool {
    move |i, _| i == 0 || i == gap
}

#[test]
fn a_column_between_two_refined_bands_is_bridged() {
    // Gap of 4 cells: column 2 alone stays between the bands' columns 1 and 3.
    let (m, before, after, bridged) = bridged_marks(gap_walls(4));
    let column = |marks: &[bool], i: usize| {
        (0..=10).all(|j| marks[j * 11 + i]) as usize + (0..=10).any(|j| marks[j * 11 + i]) as usize
    };
    assert_eq!(column(&before, 2), 0, "no band reaches column 2");
    assert_eq!(column(&after, 2), 2, "every point of column 2 is marked");
    assert_eq!(bridged, 11);
    // Nothing else changed.
    let changed: Vec<usize> = (0..m.points.len())
        .filter(|&v| before[v] != after[v])
        .collect();
    assert!(changed.iter().all(|&v| v % 11 == 2), "{changed:?}");
    // The gap is refined whole, and stays conforming.
    let (r, res) = refine(m, 1, 0);
    assert_eq!(res.bridged, vec![11]);
    r.sanity_check().expect("conforming, convex");
    approx::assert_relative_eq!(r.area(), 100.0, max_relative = 1e-12);
}

#[test]
fn a_gap_of_a_whole_cell_between_the_bands_is_left_alone() {
    // Gap of 5 cells: columns 2 and 3 each see one band only.
    let (_, before, after, bridged) = bridged_marks(gap_walls(5));
    assert_eq!(bridged, 0);
    assert_eq!(before, after);
}

#[test]
fn a_point_inside_a_bands_corner_is_not_bridged() {
    // Walls along the left side and the bottom: the point at (2, 2) has
    // marked neighbours at (1, 2) and (2, 1), corners of one of its quads.
    let (_, before, after, bridged) = bridged_marks(|i, j| i == 0 || j == 0);
    assert!(!before[2 * 11 + 2]);
    assert_eq!(bridged, 0);
    assert_eq!(before, after);
}

proptest! {
    /// Closure and bridging end at a fixpoint of both, only add marks, and
    /// leave marks the templates refine into a conforming mesh.
    #[test]
    fn closure_and_bridging_reach_a_fixpoint((mesh, raw) in grids()) {
        let mut marks = raw.clone();
        close_and_bridge(&mesh, &mut marks);
        prop_assert!(raw.iter().zip(&marks).all(|(r, m)| !r || *m));
        prop_assert!(mesh.quads.iter().all(|c| pattern(c, &marks) != Pattern::Open));
        let mut again = marks.clone();
        prop_assert_eq!(bridge_marks(&mesh, &mut again), 0);
        let (refined, _) = refine_once(mesh, &marks);
        prop_assert!(refined.sanity_check().is_ok());
    }
}
