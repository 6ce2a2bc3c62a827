//! Pillowing (Mitchell & Tautges 1995): a sheet of quads inserted along the
//! walls. Every wall point v is duplicated into v¹…vᴺ offset into the
//! fluid; the old quads take vᴺ, and each wall edge (a, b) gets the layer
//! quads (aᵏ⁻¹, bᵏ⁻¹, bᵏ, aᵏ). Afterwards no old quad has an edge on a wall,
//! which is why one layer also cleans the dual-contouring quads that had two
//! edges on the same straight wall.
//!
//! Offsets run along the bisector of the two adjacent wall-edge normals with
//! the mitre length d/cos(½·turn) (capped), so a layer keeps its height at
//! corners. At a wall foot (a wall meeting the image frame) the duplicates
//! slide along the frame instead, so the layer ends cleanly on the frame.

use crate::mesh::{PointTag, QuadMesh};
use crate::topology::BoundaryRing;
use glam::DVec2;

/// A boundary edge lies on a wall unless both ends share a frame side.
pub fn is_wall_edge(tags: &[PointTag], a: u32, b: u32) -> bool {
    tags[a as usize].frame & tags[b as usize].frame == 0
}

/// Left normal of a→b (into the fluid for a counter-clockwise boundary).
pub fn left_normal(a: DVec2, b: DVec2) -> DVec2 {
    (b - a).perp().normalize_or_zero()
}

/// Where and how far a wall point's duplicates go.
#[derive(Debug, Clone, Copy)]
pub struct Offset {
    /// Unit direction into the fluid.
    pub dir: DVec2,
    /// Length multiplier (mitre at corners, 1 on straight walls).
    pub mitre: f64,
    /// The point is a wall foot; its duplicates stay on the frame.
    pub foot: Option<u8>,
    /// Longest distance the duplicates may go (frame edge share at feet).
    pub cap: f64,
}

/// Offsets for all points on wall edges (None elsewhere).
pub fn wall_offsets(mesh: &QuadMesh, ring: &BoundaryRing) -> Vec<Option<Offset>> {
    let tags = &mesh.tags;
    (0..mesh.points.len() as u32)
        .map(|v| {
            if !ring.is_boundary(v) {
                return None;
            }
            let (p, w) = (ring.prev[v as usize], ring.next[v as usize]);
            let (in_wall, out_wall) = (is_wall_edge(tags, p, v), is_wall_edge(tags, v, w));
            let pos = |i: u32| mesh.points[i as usize];
            match (in_wall, out_wall) {
                (false, false) => None,
                (true, true) => {
                    let n1 = left_normal(pos(p), pos(v));
                    let n2 = left_normal(pos(v), pos(w));
                    let dir = (n1 + n2).normalize_or(n1);
                    let mitre = 1.0 / dir.dot(n1).max(0.5);
                    Some(Offset {
                        dir,
                        mitre,
                        foot: None,
                        cap: f64::INFINITY,
                    })
                }
                (false, true) => Some(foot_offset(mesh, v, p)),
                (true, false) => Some(foot_offset(mesh, v, w)),
            }
        })
        .collect()
}

fn foot_offset(mesh: &QuadMesh, v: u32, along: u32) -> Offset {
    let d = mesh.points[along as usize] - mesh.points[v as usize];
    let side = mesh.tags[v as usize].frame & mesh.tags[along as usize].frame;
    Offset {
        dir: d.normalize_or_zero(),
        mitre: 1.0,
        foot: Some(side),
        cap: 0.45 * d.length(),
    }
}

/// Result of a pillow: the new mesh and, per quad, its layer (0 for the
/// old quads, 1 for the layer on the wall, …).
pub struct Pillowed {
    pub mesh: QuadMesh,
    pub layer: Vec<u32>,
    /// Per new wall-layer quad, the wall edge it stands on.
    pub wall_edge: Vec<[u32; 2]>,
}

/// Inserts `distances.len()` layers; `distances` are cumulative offsets
/// from the wall, multiplied per point by `scale[v]`.
pub fn pillow(
    mesh: &QuadMesh,
    ring: &BoundaryRing,
    distances: &[f64],
    scale: &[f64],
    offsets: &[Option<Offset>],
) -> Pillowed {
    let n_layers = distances.len();
    let mut points = mesh.points.clone();
    let mut tags = mesh.tags.clone();
    // dup[v] = index of v¹ (layers follow consecutively); u32::MAX if none.
    let mut dup = vec![u32::MAX; mesh.points.len()];
    for (v, off) in offsets.iter().enumerate() {
        let Some(off) = off else { continue };
        dup[v] = points.len() as u32;
        let total = distances.last().copied().unwrap_or(0.0) * off.mitre * scale[v];
        let shrink = if total > off.cap {
            off.cap / total
        } else {
            1.0
        };
        for d in distances {
            points.push(mesh.points[v] + off.dir * (d * off.mitre * scale[v] * shrink));
            tags.push(match off.foot {
                Some(side) => PointTag {
                    frame: side,
                    wall: false,
                },
                None => PointTag::INTERIOR,
            });
        }
    }
    let outer = |v: u32| {
        if dup[v as usize] == u32::MAX {
            v
        } else {
            dup[v as usize] + n_layers as u32 - 1
        }
    };
    let mut quads: Vec<[u32; 4]> = mesh.quads.iter().map(|c| c.map(outer)).collect();
    let mut layer = vec![0u32; quads.len()];
    let mut wall_edge = Vec::new();
    let at = |v: u32, k: usize| {
        if k == 0 {
            v
        } else {
            dup[v as usize] + k as u32 - 1
        }
    };
    for [a, b] in ring.edges() {
        if !is_wall_edge(&mesh.tags, a, b) {
            continue;
        }
        for k in 1..=n_layers {
            quads.push([at(a, k - 1), at(b, k - 1), at(b, k), at(a, k)]);
            layer.push(k as u32);
            wall_edge.push([a, b]);
        }
    }
    Pillowed {
        mesh: QuadMesh {
            points,
            tags,
            quads,
        },
        layer,
        wall_edge,
    }
}
