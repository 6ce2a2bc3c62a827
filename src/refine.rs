//! Stage 4 — adaptive refinement with templates, no hanging nodes (paper
//! Fig. 1; the 3-refinement templates of Zhang's LBIE mesher).
//!
//! Wall vertices are marked; a closure step marks all four vertices of any
//! quad with two diagonal marks, so only the patterns 0, 1, 2-adjacent, 3
//! and 4 remain. Each edge is split at one third of its length
//! from each marked endpoint, and the points are shared by both quads of
//! the edge, so neighbouring templates always agree:
//! 1 mark → 3 quads, 2 adjacent → 7 quads, 3 → 8 quads, 4 → a 3×3 grid of 9.
//! Repeating the step grades the size h, h/3, h/9, … towards the wall.

use crate::mesh::{PointTag, QuadMesh};
use glam::DVec2;
use rayon::prelude::*;

/// Options of stage 4.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RefineOptions {
    /// Refinement levels at the wall; each divides the wall cell size by 3.
    /// Default 2.
    pub levels: u32,
    /// Wall element size in metres; when set it decides the number of
    /// levels (the fewest that reach it). Default: unset.
    pub wall_cell_size: Option<f64>,
    /// The wall cells are kept at least this large (metres) by using fewer
    /// levels: set from the boundary-layer thickness, so that the layers fit
    /// and hand over to core cells of a similar size. Default: unset.
    pub min_wall_cell: Option<f64>,
}

impl Default for RefineOptions {
    fn default() -> Self {
        RefineOptions {
            levels: 2,
            wall_cell_size: None,
            min_wall_cell: None,
        }
    }
}

/// The most levels allowed (each multiplies the wall cell count by about 3).
pub const MAX_LEVELS: u32 = 6;

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct RefineResult {
    pub levels: u32,
    /// Quads refined at each level.
    pub refined_per_level: Vec<usize>,
    /// Vertices the closure step marked at each level.
    pub closure_added: Vec<usize>,
}

/// Number of levels that `opts` asks for, given the starting cell size in metres.
pub fn levels_for(opts: &RefineOptions, start_cell_m: f64) -> u32 {
    let asked = match opts.wall_cell_size {
        Some(w) if w > 0.0 && w < start_cell_m => ((start_cell_m / w).ln() / 3f64.ln())
            .ceil()
            .min(MAX_LEVELS as f64) as u32,
        Some(_) => 0,
        None => opts.levels.min(MAX_LEVELS),
    };
    match opts.min_wall_cell {
        // The most levels that keep the wall cell at least this large.
        Some(m) if m > 0.0 => {
            let room = if start_cell_m > m {
                ((start_cell_m / m).ln() / 3f64.ln()).floor() as u32
            } else {
                0
            };
            asked.min(room)
        }
        _ => asked,
    }
}

/// Refines at the wall `levels` times.
pub fn refine(mut mesh: QuadMesh, levels: u32) -> (QuadMesh, RefineResult) {
    let mut res = RefineResult {
        levels,
        ..Default::default()
    };
    for _ in 0..levels {
        let marks_wall: Vec<bool> = mesh.tags.iter().map(|t| t.wall).collect();
        // Mark every vertex of the quads that touch the wall (as LBIE marks
        // the cells the contour crosses): the refined band is then a whole
        // cell thick and the transition templates sit away from the wall.
        let mut marks = marks_wall.clone();
        for c in &mesh.quads {
            if c.iter().any(|&v| marks_wall[v as usize]) {
                for &v in c {
                    marks[v as usize] = true;
                }
            }
        }
        res.closure_added.push(close_marks(&mesh, &mut marks));
        let (next, refined) = refine_once(&mesh, &marks);
        res.refined_per_level.push(refined);
        mesh = next;
    }
    (mesh, res)
}

/// The rotation r and kind of a quad's mark pattern after closure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pattern {
    None,
    One(usize),
    Adjacent(usize),
    /// Marks at r, r+1, r+2.
    Three(usize),
    All,
    /// Two diagonal marks: needs closure.
    Open,
}

fn pattern(c: &[u32; 4], marks: &[bool]) -> Pattern {
    let m = [
        marks[c[0] as usize],
        marks[c[1] as usize],
        marks[c[2] as usize],
        marks[c[3] as usize],
    ];
    match m.iter().filter(|x| **x).count() {
        0 => Pattern::None,
        1 => Pattern::One(m.iter().position(|x| *x).unwrap_or(0)),
        2 => (0..4)
            .find(|&r| m[r] && m[(r + 1) % 4])
            .map_or(Pattern::Open, Pattern::Adjacent),
        3 => Pattern::Three((0..4).find(|&r| !m[(r + 3) % 4]).unwrap_or(0)),
        4 => Pattern::All,
        _ => Pattern::Open,
    }
}

/// Marks all four vertices of quads with 3 or 2-diagonal marks until none is
/// left; returns how many vertices it marked. A worklist of the quads around
/// newly marked vertices replaces whole-mesh passes: a closure front that
/// crawls along a staircase wall would otherwise need one pass per step.
/// The result is the least fixpoint, whatever the order: marks are only added.
fn close_marks(mesh: &QuadMesh, marks: &mut [bool]) -> usize {
    let around = crate::topology::PointQuads::new(mesh);
    let mut added = 0;
    let mut work: Vec<u32> = (0..mesh.quads.len() as u32)
        .filter(|&q| pattern(&mesh.quads[q as usize], marks) == Pattern::Open)
        .collect();
    while let Some(q) = work.pop() {
        let c = mesh.quads[q as usize];
        if pattern(&c, marks) != Pattern::Open {
            continue;
        }
        for v in c {
            if !marks[v as usize] {
                marks[v as usize] = true;
                added += 1;
                work.extend(
                    around
                        .of(v)
                        .iter()
                        .copied()
                        .filter(|&n| pattern(&mesh.quads[n as usize], marks) == Pattern::Open),
                );
            }
        }
    }
    added
}

/// Edge points near each endpoint, shared by the two quads of the edge.
#[derive(Clone, Copy)]
struct EdgeSplit {
    uses: u8,
    /// Point one third from the smaller / larger endpoint id, if created.
    near: [u32; 2],
}

/// The edges one refinement splits: each edge with a marked end on a quad
/// that a template replaces, keyed by its ends (smaller id first). Sorted
/// and indexed by the smaller end, an index array instead of a hash map:
/// a point has a handful of such edges, so a lookup reads one short run.
struct SplitEdges {
    /// `first[a]..first[a + 1]`: the entries whose smaller end is a.
    first: Vec<u32>,
    /// The larger end of each entry.
    other: Vec<u32>,
    splits: Vec<EdgeSplit>,
}

impl SplitEdges {
    /// From one [`packed_key`] per use of an edge.
    fn new(points: usize, mut keys: Vec<u64>) -> Self {
        // Integers: any sort gives the same order.
        keys.par_sort_unstable();
        let mut first = vec![0u32; points + 1];
        let (mut other, mut splits) = (Vec::new(), Vec::new());
        for run in keys.chunk_by(|x, y| x == y) {
            let (a, b) = ((run[0] >> 32) as usize, run[0] as u32);
            first[a + 1] += 1;
            other.push(b);
            splits.push(EdgeSplit {
                uses: run.len().min(u8::MAX as usize) as u8,
                near: [u32::MAX; 2],
            });
        }
        for a in 0..points {
            first[a + 1] += first[a];
        }
        SplitEdges {
            first,
            other,
            splits,
        }
    }

    /// The entry of edge `key(a, b)`, if it is split.
    fn find(&self, (lo, hi): (u32, u32)) -> Option<usize> {
        let run = self.first[lo as usize] as usize..self.first[lo as usize + 1] as usize;
        let at = self.other[run.clone()].iter().position(|&o| o == hi)?;
        Some(run.start + at)
    }
}

struct Refiner<'a> {
    mesh: &'a QuadMesh,
    edges: SplitEdges,
    points: Vec<DVec2>,
    tags: Vec<PointTag>,
    quads: Vec<[u32; 4]>,
}

fn refine_once(mesh: &QuadMesh, marks: &[bool]) -> (QuadMesh, usize) {
    // One key per refined quad using each split edge: 1 means a boundary edge.
    let mut keys = Vec::new();
    for c in &mesh.quads {
        if pattern(c, marks) != Pattern::None {
            for k in 0..4 {
                let (a, b) = (c[k], c[(k + 1) % 4]);
                if marks[a as usize] || marks[b as usize] {
                    keys.push(packed_key(a, b));
                }
            }
        }
    }
    let mut r = Refiner {
        mesh,
        edges: SplitEdges::new(mesh.points.len(), keys),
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

fn key(a: u32, b: u32) -> (u32, u32) {
    (a.min(b), a.max(b))
}

/// `key(a, b)` as one sortable integer: `(smaller << 32) | larger`.
fn packed_key(a: u32, b: u32) -> u64 {
    let (lo, hi) = key(a, b);
    u64::from(lo) << 32 | u64::from(hi)
}

fn rotate(c: &[u32; 4], r: usize) -> [u32; 4] {
    [c[r], c[(r + 1) % 4], c[(r + 2) % 4], c[(r + 3) % 4]]
}

impl Refiner<'_> {
    /// The split point on edge a→b one third from `a`.
    fn edge_point(&mut self, a: u32, b: u32) -> u32 {
        let k = key(a, b);
        let slot = usize::from(a != k.0);
        let entry = self.edges.find(k);
        let split = entry.map_or(
            EdgeSplit {
                uses: 2,
                near: [u32::MAX; 2],
            },
            |e| self.edges.splits[e],
        );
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
        if let Some(e) = entry {
            self.edges.splits[e].near[slot] = id;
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

/// Tag of a point inserted on a boundary edge between points tagged a and b.
fn boundary_tag(a: PointTag, b: PointTag) -> PointTag {
    let frame = a.frame & b.frame;
    if frame != 0 {
        PointTag { frame, wall: false }
    } else {
        PointTag {
            frame: 0,
            wall: true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::unit_grid;

    #[test]
    fn split_edges_count_uses_and_find_each_edge() {
        let k = packed_key;
        // Edge 2–7 used twice, 0–1 and 5–7 once, 7–9 twice; in no order.
        let edges = SplitEdges::new(
            10,
            vec![k(7, 2), k(1, 0), k(9, 7), k(2, 7), k(5, 7), k(7, 9)],
        );
        assert_eq!(edges.first.len(), 11);
        let uses = |a, b| edges.find(key(a, b)).map(|e| edges.splits[e].uses);
        assert_eq!(uses(2, 7), Some(2));
        assert_eq!(uses(7, 2), Some(2));
        assert_eq!(uses(0, 1), Some(1));
        assert_eq!(uses(7, 5), Some(1));
        assert_eq!(uses(9, 7), Some(2));
        assert_eq!(uses(2, 9), None);
        assert_eq!(uses(0, 2), None);
        assert_eq!(edges.splits.len(), 4);
    }

    #[test]
    fn every_pattern_conforms_and_keeps_the_area() {
        // Marks on an L-shaped staircase give 1-, 2-adjacent-, 3- and 4-mark quads.
        let m = unit_grid(4, |i, j| (i <= 2 && j <= 1) || (i <= 1 && j <= 2));
        let mut marks: Vec<bool> = m.tags.iter().map(|t| t.wall).collect();
        let added = close_marks(&m, &mut marks);
        assert_eq!(added, 0, "no diagonal pattern, so closure adds nothing");
        let (r, refined) = refine_once(&m, &marks);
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
        let (r, _) = refine_once(&m, &marks);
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
}
