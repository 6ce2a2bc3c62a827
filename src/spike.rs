//! Part of the boundary-layer stage: the tip of an acute solid spike gets
//! a fan of three stacks. Before the layers go in, the two wall points
//! beside the tip slide along their wall edges to one first-layer height
//! from it, and the tip's own stack takes no mitre; with the neighbours'
//! stacks along their wall normals, the three stand at the tip like the
//! rays of a fan, each layer rounds the tip as a cap of two cells, and the
//! layer heights are those of the straight walls.
//!
//! Without it, at a convex wall corner turning by τ the one stack at the
//! tip stands on the bisector, mitred to 1/cos(τ/2) of the layer heights so
//! the layer tops meet, and the layer cells either side of it are kites as
//! wide as the wall edges at the tip. `checkMesh` judges the face between
//! two such kites (a segment of the tip's stack) by how far the line
//! through their centres passes from the face's centre, against the larger
//! of a fifth of that line and the face's half length. The kites' centres
//! lie back from the tip, inside the mitre's reach, and a thin layer's face
//! is short, so by a model of the cells (growth 1.2, turns of 105–150°)
//! the worst face reaches 4.3 with 2 layers, 9.3 with 10 on long wall
//! edges, and still 4.7 with 5 layers and 4.5 with 10 when the edges are
//! shortened to 1.5 and 0.25 stack heights; `checkMesh` calls 4 highly
//! skew. The fan's worst face in the same model is 2.3 for any number of
//! layers, with the tip's wall edges one first-layer height long (2.1 at
//! half that, 3.0 at twice). A random blob's solid spike (seed 35 of
//! `scripts/blob_sweep.py`, two layers) had 4.3, and five-layer spikes on
//! other seeds 4.0–4.7.
//!
//! A point moves along its wall edge to the tip, so it stays on the drawn
//! wall (the edge is the contour's chord). It stays where the move would
//! fold a quad around it (then it tries half and a quarter of the way),
//! and where it is a tip itself, a foot on the frame, or beside two tips.
//! A tip gets the fan only when both its neighbours reach it; otherwise it
//! keeps the mitre, and its neighbours whatever part of the way they went.

use crate::mesh::{corner_areas, QuadMesh};
use crate::pillow::is_layer_edge;
use crate::topology::{turn_deg, Topology};
use glam::DVec2;

/// Convex wall corners turning by this much or more are spike tips
/// (degrees): below it the mitred stack's kites stay under 3.3 on long
/// wall edges with two layers (3.6 at 110°).
pub const TIP_MIN_TURN_DEG: f64 = 105.0;

/// A tip's wall edges are shortened to this many first-layer heights.
pub const TIP_EDGE: f64 = 1.0;

/// The shares of the way to its target a point tries, in order.
const TRIES: [f64; 3] = [1.0, 0.5, 0.25];

/// What the spike tips need before the layers go in.
#[derive(Debug, Default)]
pub struct Tips {
    /// The core with the tips' neighbours moved; None if none moved (the
    /// core is then as it was, and not copied).
    pub moved: Option<QuadMesh>,
    /// How many wall points moved.
    pub slid: usize,
    /// The tips whose neighbours both stand within [`TIP_EDGE`] first
    /// heights: their stacks take no mitre. Ascending.
    pub fans: Vec<u32>,
}

/// The spike tips of the core and the moves of their neighbours, for
/// layers whose first height is `first` (metres); `frame_walls` as in
/// [`crate::pillow::wall_offsets_with`].
pub fn slide_to_tips(mesh: &QuadMesh, topo: &Topology, first: f64, frame_walls: u8) -> Tips {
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
    let mut tips: Vec<u32> = ring
        .edges()
        .map(|[a, _]| a)
        .filter(|&t| is_tip(t))
        .collect();
    tips.sort_unstable();
    let neighbours = |t: u32| [ring.prev[t as usize], ring.next[t as usize]];
    let mut claimed: Vec<u32> = tips.iter().flat_map(|&t| neighbours(t)).collect();
    claimed.sort_unstable();
    let once =
        |n: u32| claimed.partition_point(|&c| c <= n) - claimed.partition_point(|&c| c < n) == 1;
    let reach = TIP_EDGE * first;
    let mut moves: Vec<(u32, DVec2)> = Vec::new();
    let mut fans = Vec::new();
    for &t in &tips {
        let mut reached = 0;
        for n in neighbours(t) {
            if !plain(n) || is_tip(n) || !once(n) {
                continue;
            }
            match slide(mesh, topo, n, mesh.points[t as usize], reach) {
                Slide::Within => reached += 1,
                Slide::Whole(at) => {
                    reached += 1;
                    moves.push((n, at));
                }
                Slide::Part(at) => moves.push((n, at)),
                Slide::Stays => {}
            }
        }
        if reached == 2 {
            fans.push(t);
        }
    }
    let moved = (!moves.is_empty()).then(|| {
        let mut m = mesh.clone();
        for &(v, at) in &moves {
            m.points[v as usize] = at;
        }
        m
    });
    Tips {
        moved,
        slid: moves.len(),
        fans,
    }
}

/// Where a tip's neighbour goes.
enum Slide {
    /// It already stands within reach of the tip.
    Within,
    /// All the way, to reach of the tip.
    Whole(DVec2),
    /// Part of the way (the whole would fold a quad).
    Part(DVec2),
    /// Nowhere: every try would fold a quad.
    Stays,
}

/// The slide of wall point n towards `tip`, to `reach` from it.
fn slide(mesh: &QuadMesh, topo: &Topology, n: u32, tip: DVec2, reach: f64) -> Slide {
    let at = mesh.points[n as usize];
    let length = at.distance(tip);
    if length <= reach {
        return Slide::Within;
    }
    let target = tip + (at - tip) * (reach / length);
    // The first try is the whole way.
    let taken = TRIES
        .iter()
        .map(|&f| at.lerp(target, f))
        .enumerate()
        .find(|&(_, p)| folds_nothing(mesh, topo, n, p));
    match taken {
        Some((0, p)) => Slide::Whole(p),
        Some((_, p)) => Slide::Part(p),
        None => Slide::Stays,
    }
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
    fn the_wall_points_beside_a_spike_tip_move_along_their_edges_to_a_fan() {
        // The solid is a kite whose tip turns the wall by 138°.
        let tip = DVec2::new(2.7, 2.7);
        let mesh = grid_with_solid(tip);
        let topo = Topology::new(&mesh);
        assert!(turn_deg(&mesh, &topo.ring, 12) > TIP_MIN_TURN_DEG);
        let first = 0.2;
        let tips = slide_to_tips(&mesh, &topo, first, 0);
        assert_eq!(tips.fans, vec![12]);
        assert_eq!(tips.slid, 2);
        let moved = tips.moved.expect("moved");
        // The tip's two neighbours, (2, 1) and (1, 2); nothing else moves.
        for v in 0..mesh.points.len() {
            let (from, at) = (mesh.points[v], moved.points[v]);
            if v != 7 && v != 11 {
                assert_eq!(from, at, "{v}");
                continue;
            }
            assert!(
                (at.distance(tip) - TIP_EDGE * first).abs() < 1e-12,
                "{v}: {at}"
            );
            let along = (from - tip).perp_dot(at - tip).abs();
            assert!(along < 1e-12, "{v} left its wall edge: {at}");
        }
    }

    #[test]
    fn square_corners_move_nothing_and_near_neighbours_make_a_fan_in_place() {
        let mut square = unit_grid(4, |_, _| false);
        square.quads.remove(5);
        let topo = Topology::new(&square);
        let tips = slide_to_tips(&square, &topo, 0.2, 0);
        assert!(
            tips.moved.is_none() && tips.fans.is_empty(),
            "90° corners: {tips:?}"
        );
        // The spike's wall edges (1.84) are already within reach of a
        // first height of 2: a fan, and nothing to move or copy.
        let spike = grid_with_solid(DVec2::new(2.7, 2.7));
        let topo = Topology::new(&spike);
        let tips = slide_to_tips(&spike, &topo, 2.0, 0);
        assert!(tips.moved.is_none(), "{tips:?}");
        assert_eq!(tips.fans, vec![12]);
    }

    #[test]
    fn a_move_that_would_fold_a_quad_is_shortened_and_the_tip_keeps_its_mitre() {
        // With the point (3, 1) pulled in to (2.3, 1.2), the neighbour
        // (2, 1) moving all the way to 0.1 from the tip would fold a quad
        // around it; part of the way does not.
        let tip = DVec2::new(2.7, 2.7);
        let mut mesh = grid_with_solid(tip);
        mesh.points[8] = DVec2::new(2.3, 1.2);
        let topo = Topology::new(&mesh);
        let v = 7;
        let full = tip + (mesh.points[v] - tip) * (0.1 / mesh.points[v].distance(tip));
        assert!(!folds_nothing(&mesh, &topo, v as u32, full));
        let tips = slide_to_tips(&mesh, &topo, 0.1, 0);
        assert!(
            tips.fans.is_empty(),
            "one neighbour short of the tip: no fan"
        );
        let at = tips.moved.expect("moved").points[v];
        let share = mesh.points[v].distance(at) / mesh.points[v].distance(full);
        let near = |x: f64| (share - x).abs() < 1e-9;
        assert!(near(0.5) || near(0.25), "{share}");
    }
}
