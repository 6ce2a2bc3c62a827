//! The serial refinement as it was before the parallel one: each quad in
//! turn, its template creating the edge points it is the first to need.
//! Kept as the tests' reference, which the parallel refinement must match
//! bit for bit (same points in the same order, same tags, same quads).

use super::{boundary_tag, key, pattern, rotate, Pattern};
use crate::mesh::{PointTag, QuadMesh};
use glam::DVec2;
use std::collections::BTreeMap;

#[derive(Clone, Copy)]
struct EdgeSplit {
    uses: u32,
    near: [u32; 2],
}

struct Refiner<'a> {
    mesh: &'a QuadMesh,
    edges: BTreeMap<(u32, u32), EdgeSplit>,
    points: Vec<DVec2>,
    tags: Vec<PointTag>,
    quads: Vec<[u32; 4]>,
}

pub fn refine_once(mesh: &QuadMesh, marks: &[bool]) -> (QuadMesh, usize) {
    // Each split edge's uses by refined quads: 1 means a boundary edge.
    let mut edges: BTreeMap<(u32, u32), EdgeSplit> = BTreeMap::new();
    for c in &mesh.quads {
        if pattern(c, marks) != Pattern::None {
            for k in 0..4 {
                let (a, b) = (c[k], c[(k + 1) % 4]);
                if marks[a as usize] || marks[b as usize] {
                    edges
                        .entry(key(a, b))
                        .or_insert(EdgeSplit {
                            uses: 0,
                            near: [u32::MAX; 2],
                        })
                        .uses += 1;
                }
            }
        }
    }
    let mut r = Refiner {
        mesh,
        edges,
        points: mesh.points.clone(),
        tags: mesh.tags.clone(),
        quads: Vec::with_capacity(mesh.quads.len() * 2),
    };
    let mut refined = 0;
    for c in &mesh.quads {
        match pattern(c, marks) {
            Pattern::None | Pattern::Open => r.quads.push(*c),
            Pattern::One(rot) => {
                r.one(rotate(c, rot));
                refined += 1;
            }
            Pattern::Adjacent(rot) => {
                r.adjacent(rotate(c, rot));
                refined += 1;
            }
            Pattern::Three(rot) => {
                r.three(rotate(c, rot));
                refined += 1;
            }
            Pattern::All => {
                r.all(*c);
                refined += 1;
            }
        }
    }
    (
        QuadMesh {
            points: r.points,
            tags: r.tags,
            quads: r.quads,
        },
        refined,
    )
}

impl Refiner<'_> {
    /// The split point on edge a→b one third from `a`.
    fn edge_point(&mut self, a: u32, b: u32) -> u32 {
        let k = key(a, b);
        let slot = usize::from(a != k.0);
        let split = self.edges.get(&k).copied().unwrap_or(EdgeSplit {
            uses: 2,
            near: [u32::MAX; 2],
        });
        if split.near[slot] != u32::MAX {
            return split.near[slot];
        }
        let p = (2.0 * self.mesh.points[a as usize] + self.mesh.points[b as usize]) / 3.0;
        let tag = if split.uses == 1 {
            boundary_tag(self.mesh.tags[a as usize], self.mesh.tags[b as usize])
        } else {
            PointTag::INTERIOR
        };
        let id = self.push(p, tag);
        if let Some(e) = self.edges.get_mut(&k) {
            e.near[slot] = id;
        }
        id
    }

    fn push(&mut self, p: DVec2, tag: PointTag) -> u32 {
        self.points.push(p);
        self.tags.push(tag);
        (self.points.len() - 1) as u32
    }

    fn interior(&mut self, c: [u32; 4], u: f64, v: f64) -> u32 {
        let p = |k: usize| self.mesh.points[c[k] as usize];
        let q = (1.0 - u) * (1.0 - v) * p(0)
            + u * (1.0 - v) * p(1)
            + u * v * p(2)
            + (1.0 - u) * v * p(3);
        self.push(q, PointTag::INTERIOR)
    }

    /// v0 marked: corner square plus two quads.
    fn one(&mut self, c: [u32; 4]) {
        let e01 = self.edge_point(c[0], c[1]);
        let e03 = self.edge_point(c[0], c[3]);
        let m = self.interior(c, 1.0 / 3.0, 1.0 / 3.0);
        self.quads.extend([
            [c[0], e01, m, e03],
            [e01, c[1], c[2], m],
            [e03, m, c[2], c[3]],
        ]);
    }

    /// v0, v1 marked: three small quads along v0v1, four above; v2v3 unsplit.
    fn adjacent(&mut self, c: [u32; 4]) {
        let a1 = self.edge_point(c[0], c[1]);
        let a2 = self.edge_point(c[1], c[0]);
        let r1 = self.edge_point(c[1], c[2]);
        let l1 = self.edge_point(c[0], c[3]);
        let t = 1.0 / 3.0;
        let m11 = self.interior(c, t, t);
        let m21 = self.interior(c, 2.0 * t, t);
        let m12 = self.interior(c, t, 2.0 * t);
        let m22 = self.interior(c, 2.0 * t, 2.0 * t);
        self.quads.extend([
            [c[0], a1, m11, l1],
            [a1, a2, m21, m11],
            [a2, c[1], r1, m21],
            [l1, m11, m12, c[3]],
            [m11, m21, m22, m12],
            [m21, r1, c[2], m22],
            [m12, m22, c[2], c[3]],
        ]);
    }

    /// All marked: a 3×3 grid.
    fn all(&mut self, c: [u32; 4]) {
        let mut g = [[0u32; 4]; 4];
        g[0][0] = c[0];
        g[3][0] = c[1];
        g[3][3] = c[2];
        g[0][3] = c[3];
        g[1][0] = self.edge_point(c[0], c[1]);
        g[2][0] = self.edge_point(c[1], c[0]);
        g[3][1] = self.edge_point(c[1], c[2]);
        g[3][2] = self.edge_point(c[2], c[1]);
        g[2][3] = self.edge_point(c[2], c[3]);
        g[1][3] = self.edge_point(c[3], c[2]);
        g[0][2] = self.edge_point(c[3], c[0]);
        g[0][1] = self.edge_point(c[0], c[3]);
        for (u, col) in g.iter_mut().enumerate().take(3).skip(1) {
            for (v, cell) in col.iter_mut().enumerate().take(3).skip(1) {
                *cell = self.interior(c, u as f64 / 3.0, v as f64 / 3.0);
            }
        }
        for v in 0..3 {
            for u in 0..3 {
                self.quads
                    .push([g[u][v], g[u + 1][v], g[u + 1][v + 1], g[u][v + 1]]);
            }
        }
    }

    /// v0, v1, v2 marked, v3 not: the 3×3 grid where it exists (six quads)
    /// and two quads closing the corner at v3. Edge v2v3 is split once near
    /// v2 and v3v0 once near v0, as the neighbours expect; no closure, so a
    /// staircase wall does not spread refinement across the domain.
    fn three(&mut self, c: [u32; 4]) {
        let t = 1.0 / 3.0;
        let b1 = self.edge_point(c[0], c[1]);
        let b2 = self.edge_point(c[1], c[0]);
        let r1 = self.edge_point(c[1], c[2]);
        let r2 = self.edge_point(c[2], c[1]);
        let top = self.edge_point(c[2], c[3]);
        let left = self.edge_point(c[0], c[3]);
        let m11 = self.interior(c, t, t);
        let m21 = self.interior(c, 2.0 * t, t);
        let m12 = self.interior(c, t, 2.0 * t);
        let m22 = self.interior(c, 2.0 * t, 2.0 * t);
        self.quads.extend([
            [c[0], b1, m11, left],
            [b1, b2, m21, m11],
            [b2, c[1], r1, m21],
            [m11, m21, m22, m12],
            [m21, r1, r2, m22],
            [m22, r2, c[2], top],
            [left, m11, m12, c[3]],
            [m12, m22, top, c[3]],
        ]);
    }
}
