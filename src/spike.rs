//! Part of the boundary-layer stage: before the layers go in, the wall
//! points beside the tip of an acute solid spike slide towards the tip.
//!
//! At a convex wall corner turning by τ the stack stands on the bisector,
//! τ/2 off its neighbours' wall normals, and the layer cells either side of
//! it are kites as wide as the wall edges at the tip. `checkMesh` judges
//! the face between two such kites (a segment of the tip's stack) by how
//! far the line through their centres passes from the face's centre,
//! against the larger of a fifth of that line and the face's half length.
//! The kites' centres lie half a wall edge back from the tip and the face
//! is as short as the stack, so for wall edges much longer than the stack
//! the skewness tends to 2.5·cot(β), β = 90° − τ/2, whatever the scale:
//! past a turn of about 116° it exceeds the 4 `checkMesh` calls highly
//! skew (6.9 at 140°). With the tip's wall edges no longer than
//! [`TIP_EDGE`] stack heights it stays under 2.2 at any turn (a model of
//! the two kites at 90–150° with two layers of 0.4 and 0.6; at 2 heights it reaches 2.7).
//! A random blob's solid spike (seed 35 of `scripts/blob_sweep.py`) had
//! 4.3 there.
//!
//! A point moves along its wall edge to the tip, so it stays on the
//! drawn wall (the edge is the contour's chord), and the layer stacks'
//! heights and the wall's shape are those of the core. It stays where the
//! move would fold a quad around it (then it tries half and a quarter of
//! the way), and where it is a tip itself, a foot on the frame, or beside
//! two tips.

use crate::mesh::{corner_areas, QuadMesh};
use crate::pillow::is_layer_edge;
use crate::topology::{turn_deg, Topology};
use glam::DVec2;

/// Convex wall corners turning by this much or more are spike tips
/// (degrees): below it the kites stay under 3.3 (3.6 at 110°).
pub const TIP_MIN_TURN_DEG: f64 = 105.0;

/// A tip's wall edges are shortened to this many stack heights.
pub const TIP_EDGE: f64 = 1.5;

/// The shares of the way to its target a point tries, in order.
const TRIES: [f64; 3] = [1.0, 0.5, 0.25];

/// The core with the wall points beside spike tips moved towards them, and
/// how many moved; None (and nothing copied) if none moves. `stack` is the
/// layers' total height on a straight wall (metres); `frame_walls` as in
/// [`crate::pillow::wall_offsets_with`].
pub fn slide_to_tips(
    mesh: &QuadMesh,
    topo: &Topology,
    stack: f64,
    frame_walls: u8,
) -> Option<(QuadMesh, usize)> {
    let moves = tip_moves(mesh, topo, stack, frame_walls);
    if moves.is_empty() {
        return None;
    }
    let mut slid = mesh.clone();
    for &(v, at) in &moves {
        slid.points[v as usize] = at;
    }
    Some((slid, moves.len()))
}

/// (wall point, where it goes), ascending by point.
fn tip_moves(mesh: &QuadMesh, topo: &Topology, stack: f64, frame_walls: u8) -> Vec<(u32, DVec2)> {
    let ring = &topo.ring;
    let layered = |a: u32, b: u32| is_layer_edge(&mesh.tags, a, b, frame_walls);
    // A point with layers on both its wall edges (no foot on the frame).
    let plain = |v: u32| layered(ring.prev[v as usize], v) && layered(v, ring.next[v as usize]);
    let is_tip = |v: u32| {
        let (p, w) = (ring.prev[v as usize], ring.next[v as usize]);
        let pos = |i: u32| mesh.points[i as usize];
        // Fluid on the left: a right turn is a convex corner of the solid.
        let convex = (pos(v) - pos(p)).perp_dot(pos(w) - pos(v)) < 0.0;
        plain(v) && convex && turn_deg(mesh, ring, v) >= TIP_MIN_TURN_DEG
    };
    let reach = TIP_EDGE * stack;
    let mut claims: Vec<(u32, u32)> = ring
        .edges()
        .map(|[a, _]| a)
        .filter(|&t| is_tip(t))
        .flat_map(|t| [(ring.prev[t as usize], t), (ring.next[t as usize], t)])
        .filter(|&(n, _)| plain(n) && !is_tip(n))
        .collect();
    claims.sort_unstable();
    claims
        .chunk_by(|a, b| a.0 == b.0)
        .filter_map(|group| {
            let [(n, t)] = group else { return None };
            let (at, tip) = (mesh.points[*n as usize], mesh.points[*t as usize]);
            let length = at.distance(tip);
            if length <= reach {
                return None;
            }
            let target = tip + (at - tip) * (reach / length);
            TRIES
                .iter()
                .map(|&f| at.lerp(target, f))
                .find(|&p| folds_nothing(mesh, topo, *n, p))
                .map(|p| (*n, p))
        })
        .collect()
}

/// True if no quad around v that has all corner areas positive loses that
/// with v at `at`.
fn folds_nothing(mesh: &QuadMesh, topo: &Topology, v: u32, at: DVec2) -> bool {
    topo.around.of(v).iter().all(|&q| {
        let ids = mesh.quads[q as usize];
        let before = mesh.corners(q as usize);
        let after = ids.map(|w| if w == v { at } else { mesh.points[w as usize] });
        let unfolded = |p: [DVec2; 4]| corner_areas(p).iter().all(|&a| a > 0.0);
        !unfolded(before) || unfolded(after)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::unit_grid;

    /// A 4 × 4 grid of unit quads with the quad (1, 1)–(2, 2) taken out as
    /// the solid (its points are wall points; the outer frame takes no
    /// layers), its corner (2, 2) drawn out to `tip`.
    fn grid_with_solid(tip: DVec2) -> QuadMesh {
        let mut m = unit_grid(4, |_, _| false);
        m.quads.remove(5);
        m.points[12] = tip;
        m
    }

    #[test]
    fn the_wall_points_beside_a_spike_tip_move_along_their_edges_to_it() {
        // The solid is a kite whose tip turns the wall by 138°.
        let tip = DVec2::new(2.7, 2.7);
        let mesh = grid_with_solid(tip);
        let topo = Topology::new(&mesh);
        assert!(turn_deg(&mesh, &topo.ring, 12) > TIP_MIN_TURN_DEG);
        let moves = tip_moves(&mesh, &topo, 0.4, 0);
        let moved: Vec<u32> = moves.iter().map(|m| m.0).collect();
        assert_eq!(
            moved,
            vec![7, 11],
            "the tip's two neighbours, (2, 1) and (1, 2)"
        );
        for (v, at) in moves {
            let from = mesh.points[v as usize];
            assert!(
                (at.distance(tip) - TIP_EDGE * 0.4).abs() < 1e-12,
                "{v}: {at}"
            );
            let along = (from - tip).perp_dot(at - tip).abs();
            assert!(along < 1e-12, "{v} left its wall edge: {at}");
        }
    }

    #[test]
    fn square_corners_and_short_tip_edges_move_nothing() {
        let mut square = unit_grid(4, |_, _| false);
        square.quads.remove(5);
        let topo = Topology::new(&square);
        assert!(tip_moves(&square, &topo, 0.4, 0).is_empty(), "90° corners");
        assert!(slide_to_tips(&square, &topo, 0.4, 0).is_none());
        // The spike's wall edges (1.84) are already within 1.5 stacks of 1.3.
        let spike = grid_with_solid(DVec2::new(2.7, 2.7));
        let topo = Topology::new(&spike);
        assert!(tip_moves(&spike, &topo, 1.3, 0).is_empty());
    }

    #[test]
    fn a_move_that_would_fold_a_quad_is_shortened() {
        // With the point (3, 1) pulled in to (2.3, 1.2), the neighbour
        // (2, 1) moving all the way to 0.15 from the tip would fold a quad
        // around it; part of the way does not.
        let tip = DVec2::new(2.7, 2.7);
        let mut mesh = grid_with_solid(tip);
        mesh.points[8] = DVec2::new(2.3, 1.2);
        let topo = Topology::new(&mesh);
        let v = 7;
        let full = tip + (mesh.points[v] - tip) * (0.15 / mesh.points[v].distance(tip));
        assert!(!folds_nothing(&mesh, &topo, v as u32, full));
        let moves = tip_moves(&mesh, &topo, 0.1, 0);
        let (_, at) = moves
            .iter()
            .find(|m| m.0 == v as u32)
            .expect("moved part way");
        let share = mesh.points[v].distance(*at) / mesh.points[v].distance(full);
        let near = |x: f64| (share - x).abs() < 1e-9;
        assert!(near(0.5) || near(0.25), "{share}");
    }
}
