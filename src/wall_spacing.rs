//! Part of stage 5 (before the clean-up layer): wall points bunched at a
//! corner are spread along its walls.
//!
//! Dual contouring puts one vertex per cell, and where a corner lies near
//! the side of a cell, the neighbouring cells' vertices land next to the
//! corner's own. Two kinds of bunch come out:
//!
//! - a **hook**: the wall turns both ways within a few hundredths of
//!   a cell (the Reichstag's roof meeting its dome at 1.2 m cells: wall
//!   edges of 1.45, 0.056, 0.011 and 1.15 cells, turning by +37°, −79°
//!   and +107° where the drawing turns once by 65°);
//! - a **chamfer**: a pixel-aligned corner cut by a short edge, both ends
//!   turning the same way (+63° and +27° at a 90° corner).
//!
//! Every point of a bunch turns by more than the feature angle, so all are
//! pinned; the clean-up layer and the templates then split its tiny edges
//! into a fan of slivers that no smoothing opens (worst scaled Jacobian
//! 0.03 at that hook).
//!
//! A run of consecutive wall edges, each shorter than [`TINY`] times the
//! longer of the wall edges on either side of the run, is a bunch. Its
//! point that turns most stays: it is the corner. The others move onto the
//! two walls leading away from it, in their order along the ring: on each
//! side the farthest half way to the first point beyond the bunch, the
//! others evenly between it and the corner; then onto the isocontour. A bunch that holds a frame point is left alone, and a point
//! stays where its move would fold a quad around it that was not folded
//! before (it then tries half and a quarter of the way).

use crate::field::Field;
use crate::mesh::{corner_areas, QuadMesh};
use crate::pillow::{is_wall_edge, left_normal};
use crate::smooth::{contour_along, SmoothOptions};
use crate::topology::{turn_deg, BoundaryRing, Topology};
use glam::DVec2;

/// A wall edge shorter than this share of the wall edges beside its bunch
/// is part of the bunch.
pub const TINY: f64 = 0.1;

/// How far along the wall edge beyond the bunch its farthest point goes.
const SPREAD_REACH: f64 = 0.5;

/// Which bunches to spread, and how many points moved.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Spread {
    /// Points moved out of hooks.
    pub hook_points: usize,
    /// Points moved out of chamfers.
    pub chamfer_points: usize,
    /// Where the chamfers are, spread or not (their first points, mesh
    /// units): spreading them or not changes the mesh near these points
    /// only, and with none it changes nothing. The report gives their count.
    #[serde(rename = "chamfers", serialize_with = "count_of")]
    pub chamfer_sites: Vec<DVec2>,
}

impl Spread {
    /// Chamfers found, spread or not.
    pub fn chamfers(&self) -> usize {
        self.chamfer_sites.len()
    }
}

/// Serializes a list as its length (the reports count sites, not list them).
pub(crate) fn count_of<T, S: serde::Serializer>(items: &[T], s: S) -> Result<S::Ok, S::Error> {
    s.serialize_u64(items.len() as u64)
}

/// Spreads every hook if `opts.corner_repairs`, and every chamfer if
/// `opts.spread_chamfers` (see the module notes).
pub fn spread_bunched_corners(
    mesh: &mut QuadMesh,
    topo: &Topology,
    field: &Field,
    opts: &SmoothOptions,
) -> Spread {
    let mut spread = Spread::default();
    for run in bunches(mesh, &topo.ring) {
        if !ends_on_walls(mesh, &topo.ring, &run) {
            continue;
        }
        if is_hook(mesh, &topo.ring, &run) {
            if opts.corner_repairs {
                spread.hook_points += spread_run(mesh, topo, field, &run);
            }
        } else {
            spread.chamfer_sites.push(mesh.points[run[0] as usize]);
            if opts.spread_chamfers {
                spread.chamfer_points += spread_run(mesh, topo, field, &run);
            }
        }
    }
    spread
}

/// The bunches as runs of consecutive ring points (first and last
/// included), in ascending order of their first point.
fn bunches(mesh: &QuadMesh, ring: &BoundaryRing) -> Vec<Vec<u32>> {
    let n = mesh.points.len() as u32;
    let tiny: Vec<bool> = (0..n).map(|v| is_tiny(mesh, ring, v)).collect();
    let mut runs = Vec::new();
    for v in 0..n {
        let prev = ring.prev[v as usize];
        if !tiny[v as usize] || prev == u32::MAX || tiny[prev as usize] {
            continue;
        }
        let mut run = vec![v];
        let mut at = v;
        while tiny[at as usize] {
            at = ring.next[at as usize];
            if at == v {
                break; // a whole loop of tiny edges: nothing to anchor on
            }
            run.push(at);
        }
        if at != v {
            runs.push(run);
        }
    }
    runs
}

/// The wall edge v → next(v) is tiny beside its neighbours along the wall.
fn is_tiny(mesh: &QuadMesh, ring: &BoundaryRing, v: u32) -> bool {
    let w = ring.next[v as usize];
    if w == u32::MAX || !wall_edge(mesh, v, w) {
        return false;
    }
    let len = |a: u32, b: u32| mesh.points[a as usize].distance(mesh.points[b as usize]);
    let (p, x) = (ring.prev[v as usize], ring.next[w as usize]);
    let beside = len(p, v).max(len(w, x));
    len(v, w) < TINY * beside
}

/// Both ends on a wall, neither on the frame, and the edge itself a wall.
fn wall_edge(mesh: &QuadMesh, a: u32, b: u32) -> bool {
    let (ta, tb) = (mesh.tags[a as usize], mesh.tags[b as usize]);
    ta.wall && tb.wall && ta.frame == 0 && tb.frame == 0 && is_wall_edge(&mesh.tags, a, b)
}

/// The run is entered and left along walls (not at a wall foot).
fn ends_on_walls(mesh: &QuadMesh, ring: &BoundaryRing, run: &[u32]) -> bool {
    let (first, last) = (run[0], run[run.len() - 1]);
    wall_edge(mesh, ring.prev[first as usize], first)
        && wall_edge(mesh, last, ring.next[last as usize])
}

/// The run turns both ways: left at some point, right at another.
fn is_hook(mesh: &QuadMesh, ring: &BoundaryRing, run: &[u32]) -> bool {
    let signed: Vec<f64> = run.iter().map(|&v| signed_turn(mesh, ring, v)).collect();
    signed.iter().any(|&t| t > 0.0) && signed.iter().any(|&t| t < 0.0)
}

/// The turn at boundary point v in radians, positive to the left.
fn signed_turn(mesh: &QuadMesh, ring: &BoundaryRing, v: u32) -> f64 {
    let at = |i: u32| mesh.points[i as usize];
    let (p, w) = (ring.prev[v as usize], ring.next[v as usize]);
    let (a, b) = (at(v) - at(p), at(w) - at(v));
    a.perp_dot(b).atan2(a.dot(b))
}

/// Spreads one run; returns how many of its points moved.
fn spread_run(mesh: &mut QuadMesh, topo: &Topology, field: &Field, run: &[u32]) -> usize {
    let ring = &topo.ring;
    let at = |v: u32| mesh.points[v as usize];
    // The corner: the point that turns most (the first of equals).
    let turns: Vec<f64> = run.iter().map(|&v| turn_deg(mesh, ring, v)).collect();
    let corner = (0..run.len()).fold(0, |best, k| if turns[k] > turns[best] { k } else { best });
    let before = at(ring.prev[run[0] as usize]);
    let after = at(ring.next[run[run.len() - 1] as usize]);
    let c = at(run[corner]);
    let reach = 0.5 * before.distance(c).max(c.distance(after));
    let onto = |on_chord: DVec2, normal: DVec2| {
        contour_along(field, on_chord, normal, reach).unwrap_or(on_chord)
    };
    let mut targets: Vec<(u32, DVec2)> = Vec::new();
    // On each side the farthest point goes half way along the wall edge to
    // the first point beyond the bunch, the others evenly between it and the
    // corner. (Spreading them evenly over the whole edge moved the
    // Reichstag's roof-dome hook points 6 and 12 px along an 18 px edge on
    // 1.2 m cells, which folded their quads at every step tried.)
    let m = corner as f64;
    for (k, &v) in run[..corner].iter().enumerate() {
        let t = 1.0 - SPREAD_REACH * (m - k as f64) / m;
        targets.push((v, onto(before.lerp(c, t), left_normal(before, c))));
    }
    let m = (run.len() - 1 - corner) as f64;
    for (k, &v) in run[corner + 1..].iter().enumerate() {
        let t = SPREAD_REACH * (k + 1) as f64 / m;
        targets.push((v, onto(c.lerp(after, t), left_normal(c, after))));
    }
    targets
        .into_iter()
        .filter(|&(v, target)| move_unfolded(mesh, topo, v, target))
        .count()
}

/// Moves v towards `target` (the whole way, else half, else a quarter)
/// where no quad around it that was unfolded becomes folded; false if it
/// stays.
fn move_unfolded(mesh: &mut QuadMesh, topo: &Topology, v: u32, target: DVec2) -> bool {
    let quads = topo.around.of(v);
    let unfolded = |mesh: &QuadMesh, q: u32| {
        corner_areas(mesh.corners(q as usize))
            .iter()
            .all(|&a| a > 0.0)
    };
    let was: Vec<bool> = quads.iter().map(|&q| unfolded(mesh, q)).collect();
    let old = mesh.points[v as usize];
    for f in [1.0, 0.5, 0.25] {
        mesh.points[v as usize] = old.lerp(target, f);
        let folds = quads
            .iter()
            .zip(&was)
            .any(|(&q, &was_unfolded)| was_unfolded && !unfolded(mesh, q));
        if !folds {
            return true;
        }
    }
    mesh.points[v as usize] = old;
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::PointTag;

    /// One row of quads on a wall through `wall` (left to right, fluid
    /// above), their tops on the frame at y = 2; no isocontour anywhere
    /// (an all-fluid field), so moved points stay on their chords.
    fn strip(wall: &[(f64, f64)]) -> (QuadMesh, Topology, Field) {
        let n = wall.len();
        let mut mesh = QuadMesh::default();
        for &(x, y) in wall {
            mesh.points.push(DVec2::new(x, y));
            mesh.tags.push(PointTag {
                frame: 0,
                wall: true,
            });
        }
        for &(x, _) in wall {
            mesh.points.push(DVec2::new(x, 2.0));
            mesh.tags.push(PointTag {
                frame: 1,
                wall: false,
            });
        }
        for i in 0..n as u32 - 1 {
            let n = n as u32;
            mesh.quads.push([i, i + 1, n + i + 1, n + i]);
        }
        let topo = Topology::new(&mesh);
        let field = Field::from_values(12, 4, vec![100.0; 48], 1.0);
        (mesh, topo, field)
    }

    fn chamfers(spread_chamfers: bool) -> SmoothOptions {
        SmoothOptions {
            spread_chamfers,
            ..Default::default()
        }
    }

    /// A wall turning left by 53°, right by 106° and left by 53° within 0.05.
    const HOOK: [(f64, f64); 7] = [
        (3.0, 0.0),
        (4.0, 0.0),
        (4.97, 0.0),
        (4.985, 0.02),
        (5.0, 0.0),
        (6.0, 0.0),
        (7.0, 0.0),
    ];

    fn all_unfolded(mesh: &QuadMesh) -> bool {
        (0..mesh.quads.len()).all(|q| corner_areas(mesh.corners(q)).iter().all(|&a| a > 0.0))
    }

    #[test]
    fn a_hook_keeps_its_sharpest_point_and_spreads_the_others() {
        let wall = HOOK;
        let (mut mesh, topo, field) = strip(&wall);
        let spread = spread_bunched_corners(&mut mesh, &topo, &field, &chamfers(false));
        assert_eq!(spread.hook_points, 2, "{spread:?}");
        assert_eq!(spread.chamfers(), 0);
        let corner = DVec2::new(4.985, 0.02);
        assert_eq!(mesh.points[3], corner, "the sharpest point stays");
        let before = DVec2::new(4.0, 0.0).lerp(corner, 0.5);
        let after = corner.lerp(DVec2::new(6.0, 0.0), 0.5);
        approx::assert_relative_eq!(mesh.points[2].x, before.x, epsilon = 1e-12);
        approx::assert_relative_eq!(mesh.points[4].x, after.x, epsilon = 1e-12);
        assert!(all_unfolded(&mesh));
    }

    #[test]
    fn a_chamfer_moves_only_when_asked() {
        // Left by 26.6°, then by 3.7° more, 0.022 apart: one way only.
        let wall = [
            (3.0, 0.0),
            (4.0, 0.0),
            (4.97, 0.0),
            (4.99, 0.01),
            (6.0, 0.6),
            (7.0, 1.0),
        ];
        let (mut left, topo, field) = strip(&wall);
        let spread = spread_bunched_corners(&mut left, &topo, &field, &chamfers(false));
        assert_eq!(
            (spread.chamfers(), spread.chamfer_points),
            (1, 0),
            "{spread:?}"
        );
        assert_eq!(left.points, strip(&wall).0.points, "nothing moves");
        let (mut spreaded, topo, field) = strip(&wall);
        let spread = spread_bunched_corners(&mut spreaded, &topo, &field, &chamfers(true));
        assert_eq!(spread.chamfer_points, 1, "{spread:?}");
        assert_eq!(
            spreaded.points[2],
            DVec2::new(4.97, 0.0),
            "the sharper point stays"
        );
        assert!(spreaded.points[3].distance(DVec2::new(4.99, 0.01)) > 0.4);
        assert!(all_unfolded(&spreaded));
    }

    #[test]
    fn without_corner_repairs_a_hook_stays() {
        let wall = HOOK;
        let (mut mesh, topo, field) = strip(&wall);
        let opts = SmoothOptions {
            corner_repairs: false,
            ..Default::default()
        };
        let spread = spread_bunched_corners(&mut mesh, &topo, &field, &opts);
        assert_eq!(spread, Spread::default());
        assert_eq!(mesh.points, strip(&wall).0.points);
    }

    #[test]
    fn even_wall_edges_make_no_bunch() {
        let wall = [(3.0, 0.0), (4.0, 0.0), (4.5, 0.3), (5.0, 0.0), (6.0, 0.0)];
        let (mut mesh, topo, field) = strip(&wall);
        let spread = spread_bunched_corners(&mut mesh, &topo, &field, &chamfers(true));
        assert_eq!(spread, Spread::default());
    }
}
