//! The mesher's own quad mesh: points, counter-clockwise quads and a tag per
//! point saying where it sits (interior, on a wall, on the image frame).
//! `sanity_check` verifies the invariants every stage must keep.

use glam::DVec2;
use rayon::prelude::*;
use std::borrow::Cow;

/// A side of the image frame (or of the extended far-field box).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
pub enum Side {
    Left,
    Right,
    Bottom,
    Top,
}

impl Side {
    pub const ALL: [Side; 4] = [Side::Left, Side::Right, Side::Bottom, Side::Top];
    pub fn bit(self) -> u8 {
        match self {
            Side::Left => 1,
            Side::Right => 2,
            Side::Bottom => 4,
            Side::Top => 8,
        }
    }
}

/// Where a point lies. Frame sides are a bit set so that frame corners and
/// the feet of walls standing on the frame carry both facts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PointTag {
    /// Bit set of `Side`s whose line the point lies on.
    pub frame: u8,
    /// The point lies on the isocontour (a solid's wall).
    pub wall: bool,
}

impl PointTag {
    pub const INTERIOR: PointTag = PointTag {
        frame: 0,
        wall: false,
    };
    pub fn on_side(self, s: Side) -> bool {
        self.frame & s.bit() != 0
    }
    pub fn with_side(mut self, s: Side) -> Self {
        self.frame |= s.bit();
        self
    }
    pub fn is_boundary(self) -> bool {
        self.frame != 0 || self.wall
    }
    /// Moving this point is allowed only along its boundary line/curve.
    pub fn is_fixed_corner(self) -> bool {
        self.frame.count_ones() >= 2 || (self.frame != 0 && self.wall)
    }
}

#[derive(Debug, Clone, Default)]
pub struct QuadMesh {
    pub points: Vec<DVec2>,
    pub tags: Vec<PointTag>,
    /// Counter-clockwise quads (indices into `points`).
    pub quads: Vec<[u32; 4]>,
}

/// A boundary edge: `nodes` run counter-clockwise around `quad`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoundaryEdge {
    pub nodes: [u32; 2],
    pub quad: u32,
}

/// Why a mesh fails its invariants; carries the ids involved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshDefect {
    #[error("quad {quad} refers to point {point}, but there are only {points} points")]
    PointOutOfRange {
        quad: u32,
        point: u32,
        points: usize,
    },
    #[error("quad {quad} repeats point {point}")]
    RepeatedPoint { quad: u32, point: u32 },
    #[error("quad {quad} is inverted or degenerate (corner {corner} area {area:e})")]
    Inverted { quad: u32, corner: usize, area: f64 },
    #[error("quad {quad} is collapsed: its shortest edge is {ratio:e} of its longest")]
    Collapsed { quad: u32, ratio: f64 },
    #[error("edge ({a}, {b}) is used {count} times in the same direction (quads {quads:?})")]
    EdgeSameDirection {
        a: u32,
        b: u32,
        count: usize,
        quads: Vec<u32>,
    },
    #[error("point {point} is used by no quad")]
    UnusedPoint { point: u32 },
    #[error("point {point} is not a finite coordinate")]
    NonFinite { point: u32 },
    #[error("boundary is not a set of closed simple loops at point {point} ({out} edges leave, {into} enter)")]
    OpenBoundary { point: u32, out: usize, into: usize },
    #[error("point {point} lies on a boundary edge but is tagged interior")]
    UntaggedBoundary { point: u32 },
    #[error("tags has {tags} entries for {points} points")]
    TagCount { tags: usize, points: usize },
}

/// Counts of what `sanity_check` verified.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SanityReport {
    pub quads: usize,
    pub points: usize,
    pub interior_edges: usize,
    pub boundary_edges: usize,
    pub boundary_loops: usize,
}

/// Bit k set where corner k of the quad is point v. Built without a branch
/// per corner: which corner v is varies from quad to quad, and a search
/// that stops at the match mispredicts in the hot loops that ask.
#[inline]
pub(crate) fn corner_mask(c: [u32; 4], v: u32) -> u8 {
    (c[0] == v) as u8
        | ((c[1] == v) as u8) << 1
        | ((c[2] == v) as u8) << 2
        | ((c[3] == v) as u8) << 3
}

/// An n×n grid of unit squares for tests: frame points tagged as on a
/// frame side, walls where `wall(i, j)` says.
#[cfg(test)]
pub(crate) fn unit_grid(n: usize, wall: impl Fn(usize, usize) -> bool) -> QuadMesh {
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let mut m = QuadMesh::default();
    for j in 0..=n {
        for i in 0..=n {
            m.points.push(DVec2::new(i as f64, j as f64));
            let frame = i == 0 || j == 0 || i == n || j == n;
            m.tags.push(PointTag {
                frame: if frame { 1 } else { 0 },
                wall: wall(i, j),
            });
        }
    }
    for j in 0..n {
        for i in 0..n {
            m.quads
                .push([id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    m
}

/// The quad `c` with corner k at `at`. Each corner is chosen, not written
/// over: storing into a copy at a run-time index and then reading the copy
/// back as whole vectors defeats the processor's store forwarding, a stall
/// that was a quarter of the smoother's quality test.
#[inline]
pub fn with_corner(c: &[DVec2; 4], k: usize, at: DVec2) -> [DVec2; 4] {
    let pick = |i: usize| DVec2::select(glam::BVec2::splat(i == k), at, c[i]);
    [pick(0), pick(1), pick(2), pick(3)]
}

/// Signed area of corner k of a quad: (L_{k-1} × L_k), with L_k = P_{k+1}−P_k.
#[inline]
pub fn corner_areas(p: [DVec2; 4]) -> [f64; 4] {
    corner_areas_of(&edge_vectors(&p))
}

/// The edge vectors `L_k = P_{k+1} − P_k` of a quad.
#[inline]
pub fn edge_vectors(p: &[DVec2; 4]) -> [DVec2; 4] {
    [p[1] - p[0], p[2] - p[1], p[3] - p[2], p[0] - p[3]]
}

/// Signed corner areas `L_{k−1} × L_k` from a quad's edge vectors: for a
/// caller that needs the edges anyway (the same bits as `corner_areas`).
/// Positive at convex corners of a counter-clockwise quad.
#[inline]
pub fn corner_areas_of(l: &[DVec2; 4]) -> [f64; 4] {
    [
        l[3].perp_dot(l[0]),
        l[0].perp_dot(l[1]),
        l[1].perp_dot(l[2]),
        l[2].perp_dot(l[3]),
    ]
}

/// A quad whose shortest edge is below this share of its longest is
/// collapsed, even with four positive corners: no solver takes an edge a
/// millionth of its neighbour, and corner sines cannot see it (the
/// vanishing edge keeps its direction). Legitimate boundary-layer cells
/// stay far above it (y+ = 1 on a 1 m wall cell is about 1e-5).
pub const COLLAPSED_EDGE_RATIO: f64 = 1e-6;

/// The edge ratio of a collapsed quad, None for a sound one.
fn collapsed_edge_ratio(p: [DVec2; 4]) -> Option<f64> {
    let edges = [0, 1, 2, 3].map(|k| p[k].distance(p[(k + 1) % 4]));
    let longest = edges.iter().copied().fold(0.0, f64::max);
    let shortest = edges.iter().copied().fold(f64::INFINITY, f64::min);
    let ratio = shortest / longest;
    (ratio < COLLAPSED_EDGE_RATIO || !ratio.is_finite()).then_some(ratio)
}

impl QuadMesh {
    /// Always inlined: out of line, each call returned its 64 bytes through
    /// memory, and the smoother, the checks and the metrics call it for
    /// every quad they read.
    #[inline(always)]
    pub fn corners(&self, q: usize) -> [DVec2; 4] {
        let c = self.quads[q];
        [
            self.points[c[0] as usize],
            self.points[c[1] as usize],
            self.points[c[2] as usize],
            self.points[c[3] as usize],
        ]
    }

    /// Total area of the quads (m² once scaled to metres).
    pub fn area(&self) -> f64 {
        (0..self.quads.len())
            .map(|q| {
                let p = self.corners(q);
                0.5 * ((p[2] - p[0]).perp_dot(p[3] - p[1]))
            })
            .sum()
    }

    /// Boundary edges in a deterministic order (by quad, then local edge).
    /// An edge a→b is on the boundary when no quad around `a` has b→a.
    pub fn boundary_edges(&self) -> Vec<BoundaryEdge> {
        self.scan_edges(&crate::topology::PointQuads::new(self))
            .boundary
    }

    /// One pass over the points, for the boundary edges and the repeated
    /// edge check at once. Per point a: the edges a→b of its quads whose b
    /// is a's predecessor in none of them (that quad would hold b→a), and
    /// whether two of its quads leave a towards the same point. Each quad's
    /// corners are read once per point, not once per edge and neighbour.
    pub(crate) fn scan_edges(&self, around: &crate::topology::PointQuads) -> EdgeScan {
        let (repeated, boundary) = self.scan_points(around, self.points.len(), |i| i as u32);
        EdgeScan {
            repeated: Some(repeated),
            boundary,
        }
    }

    /// The boundary edges of [`QuadMesh::scan_edges`], from the points
    /// tagged boundary alone: a boundary edge's points lie on the boundary,
    /// and every stage's check asserts that they are tagged so. The
    /// repeated-edge flag is left unknown, so a check given this scan scans
    /// again. The boundary is a small share of the points, so this costs a
    /// small share of the full scan.
    pub(crate) fn scan_tagged_boundary(&self, around: &crate::topology::PointQuads) -> EdgeScan {
        let tagged: Vec<u32> = (0..self.points.len() as u32)
            .into_par_iter()
            .filter(|&v| self.tags[v as usize].is_boundary())
            .collect();
        let (_, boundary) = self.scan_points(around, tagged.len(), |i| tagged[i]);
        EdgeScan {
            repeated: None,
            boundary,
        }
    }

    /// The scan of `scan_edges` over the points `point(0..count)`, in
    /// parallel chunks: whether a repeated edge was seen, and the boundary
    /// edges found, by quad and local edge.
    fn scan_points(
        &self,
        around: &crate::topology::PointQuads,
        count: usize,
        point: impl Fn(usize) -> u32 + Sync,
    ) -> (bool, Vec<BoundaryEdge>) {
        const CHUNK: usize = 4096;
        // Per chunk: a repeated edge seen, and (quad, local edge, a, b).
        type Found = Vec<(u32, u8, u32, u32)>;
        let per_chunk: Vec<(bool, Found)> = (0..count.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut found = Vec::new();
                let mut repeated = false;
                let (mut preds, mut succs) = (Vec::new(), Vec::new());
                for a in (c * CHUNK..((c + 1) * CHUNK).min(count)).map(&point) {
                    preds.clear();
                    succs.clear();
                    for (q, k, pred, succ) in self.corners_of(around, a) {
                        preds.push(pred);
                        succs.push((q, k, succ));
                    }
                    // Whole folds, not short-circuits: where the match
                    // lies varies, and a branch on it mispredicts.
                    for (i, &(q, k, b)) in succs.iter().enumerate() {
                        repeated |= succs[..i].iter().fold(false, |r, s| r | (s.2 == b));
                        if !preds.iter().fold(false, |r, &p| r | (p == b)) {
                            found.push((q, k, a, b));
                        }
                    }
                }
                (repeated, found)
            })
            .collect();
        let repeated = per_chunk.iter().any(|(r, _)| *r);
        let mut found: Found = per_chunk.into_iter().flat_map(|(_, f)| f).collect();
        // By quad, then local edge: the order the callers rely on.
        found.par_sort_unstable_by_key(|&(q, k, _, _)| (q, k));
        let boundary = found
            .into_iter()
            .map(|(q, _, a, b)| BoundaryEdge {
                nodes: [a, b],
                quad: q,
            })
            .collect();
        (repeated, boundary)
    }

    /// The corners at point a of the quads around it: (quad, local index,
    /// the corner before a, the corner after a).
    fn corners_of<'a>(
        &'a self,
        around: &'a crate::topology::PointQuads,
        a: u32,
    ) -> impl Iterator<Item = (u32, u8, u32, u32)> + 'a {
        around.of(a).iter().flat_map(move |&q| {
            let c = self.quads[q as usize];
            // Read lowest first (see `corner_mask`: mispredicting a search
            // for a's corner was most of the scan's time).
            let mut mask = corner_mask(c, a);
            std::iter::from_fn(move || {
                if mask == 0 {
                    return None;
                }
                let k = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                Some((q, k as u8, c[(k + 3) % 4], c[(k + 1) % 4]))
            })
        })
    }

    /// The invariants of a valid conforming all-quad mesh:
    /// indices in range, no repeated corner, every corner strictly convex-positive
    /// (no inverted or degenerate quad), each directed edge used once (so every
    /// interior edge is shared by exactly two quads with opposite orientation,
    /// which also rules out hanging nodes), no unused point, the boundary made of
    /// closed simple loops (one edge in and one out at each boundary point), and
    /// boundary points tagged as such.
    pub fn sanity_check(&self) -> Result<SanityReport, MeshDefect> {
        self.check(true, None).map(|(report, _)| report)
    }

    /// `sanity_check`, also handing back the boundary edges it found (in
    /// quad order, as [`QuadMesh::boundary_edges`]) for a caller that
    /// needs them next.
    pub fn sanity_check_keeping_boundary(
        &self,
    ) -> Result<(SanityReport, Vec<BoundaryEdge>), MeshDefect> {
        self.check(true, None)
            .map(|(report, scan)| (report, scan.into_owned().boundary))
    }

    /// `sanity_check` with the maps of these very quads at hand (a stage
    /// that moved points only): the point → quads map and the edge scan are
    /// not built again.
    pub fn sanity_check_with(
        &self,
        topo: &crate::topology::Topology,
    ) -> Result<SanityReport, MeshDefect> {
        self.check(true, Some((&topo.around, topo.ring.scan())))
            .map(|(report, _)| report)
    }

    /// The same invariants, except that quads need only a positive total
    /// area, not four positive corners: dual contouring and the templates may
    /// leave non-convex quads at the wall that stage 5 repairs.
    pub fn sanity_check_topology(&self) -> Result<SanityReport, MeshDefect> {
        self.check(false, None).map(|(report, _)| report)
    }

    /// Index range, repeated corners and orientation of one quad.
    fn quad_defect(&self, q: usize, strict: bool) -> Option<MeshDefect> {
        let c = self.quads[q];
        let n = self.points.len();
        for (k, &v) in c.iter().enumerate() {
            if v as usize >= n {
                return Some(MeshDefect::PointOutOfRange {
                    quad: q as u32,
                    point: v,
                    points: n,
                });
            }
            if c[..k].contains(&v) {
                return Some(MeshDefect::RepeatedPoint {
                    quad: q as u32,
                    point: v,
                });
            }
        }
        let p = self.corners(q);
        let positive = |x: f64| x.partial_cmp(&0.0) == Some(std::cmp::Ordering::Greater);
        if strict {
            if let Some(ratio) = collapsed_edge_ratio(p) {
                return Some(MeshDefect::Collapsed {
                    quad: q as u32,
                    ratio,
                });
            }
            let areas = corner_areas(p);
            let (corner, &area) = areas.iter().enumerate().find(|(_, a)| !positive(**a))?;
            Some(MeshDefect::Inverted {
                quad: q as u32,
                corner,
                area,
            })
        } else {
            let area = 0.5 * (p[2] - p[0]).perp_dot(p[3] - p[1]);
            (!positive(area)).then_some(MeshDefect::Inverted {
                quad: q as u32,
                corner: 0,
                area,
            })
        }
    }

    /// The checks, and the edge scan they used (borrowed when it was known,
    /// so a caller that drops it copies nothing).
    fn check<'a>(
        &self,
        strict: bool,
        known: Option<(&'a crate::topology::PointQuads, &'a EdgeScan)>,
    ) -> Result<(SanityReport, Cow<'a, EdgeScan>), MeshDefect> {
        let n = self.points.len();
        if self.tags.len() != n {
            return Err(MeshDefect::TagCount {
                tags: self.tags.len(),
                points: n,
            });
        }
        if let Some(i) = first_where(n, |i| !self.points[i].is_finite()) {
            return Err(MeshDefect::NonFinite { point: i as u32 });
        }
        if let Some(defect) = (0..self.quads.len())
            .into_par_iter()
            .find_map_first(|q| self.quad_defect(q, strict))
        {
            return Err(defect);
        }
        // Edges through the point → quads map: no hash map, parallel, and
        // the first defect in quad order is the one reported. (Indices are
        // in range by now.) A point no quad uses has no quads around it.
        let built;
        let (around, known_scan) = match known {
            Some((a, scan)) => (a, Some(scan)),
            None => {
                built = crate::topology::PointQuads::new(self);
                (&built, None)
            }
        };
        if let Some(point) = first_where(n, |v| around.of(v as u32).is_empty()) {
            return Err(MeshDefect::UnusedPoint {
                point: point as u32,
            });
        }
        let using = |a: u32, b: u32| {
            around.of(a).iter().copied().filter(move |&q| {
                let c = &self.quads[q as usize];
                (0..4).any(|k| c[k] == a && c[(k + 1) % 4] == b)
            })
        };
        // Almost always there is none: find that out per point first (each
        // quad read once per corner), and only then look for the first
        // defect in quad order.
        // A scan of the tagged points alone does not know about repeated
        // edges, nor can it vouch for the tags: scan again.
        let scan = match known_scan.filter(|s| s.repeated.is_some()) {
            Some(scan) => Cow::Borrowed(scan),
            None => Cow::Owned(self.scan_edges(around)),
        };
        let edge_defect = if scan.repeated == Some(false) {
            None
        } else {
            (0..self.quads.len()).into_par_iter().find_map_first(|q| {
                let c = self.quads[q];
                (0..4).find_map(|k| {
                    let (a, b) = (c[k], c[(k + 1) % 4]);
                    // Allocates only for the defect itself.
                    (using(a, b).count() > 1).then(|| {
                        let quads: Vec<u32> = using(a, b).collect();
                        MeshDefect::EdgeSameDirection {
                            a,
                            b,
                            count: quads.len(),
                            quads,
                        }
                    })
                })
            })
        };
        if let Some(defect) = edge_defect {
            return Err(defect);
        }
        let boundary_edges = &scan.boundary;
        let boundary = boundary_edges.len();
        let interior = 4 * self.quads.len() - boundary;
        for e in boundary_edges {
            let a = e.nodes[0];
            if !self.tags[a as usize].is_boundary() {
                return Err(MeshDefect::UntaggedBoundary { point: a });
            }
        }
        let loops = boundary_loops(boundary_edges)?;
        let report = SanityReport {
            quads: self.quads.len(),
            points: n,
            interior_edges: interior / 2,
            boundary_edges: boundary,
            boundary_loops: loops,
        };
        Ok((report, scan))
    }
}

/// The lowest i below n with `bad(i)`, searched in parallel over blocks of
/// ids, each block serially: rayon's per-item `find_first` over 4.6M points
/// took 26 ms, five times the serial loop.
pub(crate) fn first_where(n: usize, bad: impl Fn(usize) -> bool + Sync) -> Option<usize> {
    const BLOCK: usize = 1 << 16;
    (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .find_map_first(|b| (b * BLOCK..((b + 1) * BLOCK).min(n)).find(|&i| bad(i)))
}

/// What [`QuadMesh::scan_edges`] finds. It depends on the quads alone, so
/// a stage that moves points only can keep it (`Topology` does).
#[derive(Debug, Clone)]
pub(crate) struct EdgeScan {
    /// Some directed edge is used by two quads; None when only the
    /// boundary-tagged points were scanned.
    pub repeated: Option<bool>,
    /// By quad, then local edge.
    pub boundary: Vec<BoundaryEdge>,
}

/// The number of closed loops the boundary edges form, or the first point
/// (lowest index) where a loop is open or branches: as many edges in as
/// out, at most one each. Works on the boundary's points alone (sorted
/// edge lists), not on arrays over every point of the mesh.
fn boundary_loops(edges: &[BoundaryEdge]) -> Result<usize, MeshDefect> {
    let mut out: Vec<[u32; 2]> = edges.iter().map(|e| e.nodes).collect();
    let mut into: Vec<u32> = edges.iter().map(|e| e.nodes[1]).collect();
    // Plain integers: any sort, serial or parallel, gives the same order.
    out.par_sort_unstable();
    into.par_sort_unstable();
    // Per point on the boundary, ascending: (point, edges out, edges in).
    let mut degrees: Vec<(u32, usize, usize)> = Vec::new();
    let (mut i, mut j) = (0, 0);
    while i < out.len() || j < into.len() {
        let v = match (out.get(i), into.get(j)) {
            (Some(o), Some(&b)) => o[0].min(b),
            (Some(o), None) => o[0],
            (None, Some(&b)) => b,
            (None, None) => break,
        };
        let (i0, j0) = (i, j);
        while out.get(i).is_some_and(|o| o[0] == v) {
            i += 1;
        }
        while into.get(j) == Some(&v) {
            j += 1;
        }
        degrees.push((v, i - i0, j - j0));
    }
    if let Some(&(point, o, n)) = degrees.iter().find(|(_, o, n)| o != n || *o > 1) {
        return Err(MeshDefect::OpenBoundary {
            point,
            out: o,
            into: n,
        });
    }
    // Each point now has one edge out and one in: the edges are cycles.
    let next = |v: u32| out[out.partition_point(|o| o[0] < v)][1];
    let mut seen = vec![false; out.len()];
    let mut loops = 0;
    for start in 0..out.len() {
        if seen[start] {
            continue;
        }
        loops += 1;
        let mut k = start;
        while !seen[k] {
            seen[k] = true;
            let w = next(out[k][0]);
            k = out.partition_point(|o| o[0] < w);
        }
    }
    Ok(loops)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two unit squares side by side, all points on the boundary.
    fn two_quads() -> QuadMesh {
        let points = [(0., 0.), (1., 0.), (2., 0.), (0., 1.), (1., 1.), (2., 1.)]
            .map(|(x, y)| DVec2::new(x, y))
            .to_vec();
        QuadMesh {
            tags: vec![
                PointTag {
                    frame: 1,
                    wall: false
                };
                6
            ],
            points,
            quads: vec![[0, 1, 4, 3], [1, 2, 5, 4]],
        }
    }

    #[test]
    fn first_where_finds_the_lowest_across_blocks() {
        let n = 5 * (1 << 16) + 17;
        for hits in [
            vec![],
            vec![n - 1],
            vec![3 << 16, 1 << 16, n - 1],
            vec![0, 70_000],
        ] {
            let found = first_where(n, |i| hits.contains(&i));
            assert_eq!(found, hits.iter().copied().min(), "{hits:?}");
        }
        assert_eq!(first_where(0, |_| true), None);
    }

    #[test]
    fn with_corner_is_the_copy_written_over() {
        let c = [
            DVec2::new(1.0, -0.0),
            DVec2::new(f64::NAN, 2.0),
            DVec2::new(3.0, f64::INFINITY),
            DVec2::new(-4.0, 5.0),
        ];
        let bits = |q: [DVec2; 4]| q.map(|p| (p.x.to_bits(), p.y.to_bits()));
        for at in [DVec2::new(-0.0, 7.5), DVec2::NAN, DVec2::ZERO] {
            for k in 0..4 {
                let mut written = c;
                written[k] = at;
                assert_eq!(bits(with_corner(&c, k, at)), bits(written), "corner {k}");
            }
        }
    }

    #[test]
    fn a_valid_mesh_passes_with_its_counts() {
        let r = two_quads().sanity_check().expect("valid");
        assert_eq!(
            (
                r.quads,
                r.points,
                r.interior_edges,
                r.boundary_edges,
                r.boundary_loops
            ),
            (2, 6, 1, 6, 1)
        );
    }

    #[test]
    fn the_check_with_kept_maps_finds_what_the_full_check_finds() {
        // Valid; a repeated directed edge; an untagged boundary point.
        let valid = two_quads();
        let mut repeated = two_quads();
        repeated.quads.push([0, 1, 4, 3]);
        let mut untagged = two_quads();
        untagged.tags[4] = PointTag::INTERIOR;
        for m in [valid, repeated, untagged] {
            let full = m.sanity_check();
            // Maps whose ring came from the tags alone know nothing of
            // repeated edges and trust the tags: the check scans again.
            for topo in [
                crate::topology::Topology::new(&m),
                crate::topology::Topology::from_tags(&m),
            ] {
                let kept = m.sanity_check_with(&topo);
                assert_eq!(format!("{kept:?}"), format!("{full:?}"));
            }
        }
        let (report, edges) = two_quads().sanity_check_keeping_boundary().expect("valid");
        assert_eq!(edges, two_quads().boundary_edges());
        assert_eq!(report.boundary_edges, edges.len());
    }

    #[test]
    fn the_tagged_points_hold_the_boundary_of_a_well_tagged_mesh() {
        // Three by two quads of a grid: the two middle points are interior.
        let mut m = QuadMesh::default();
        for j in 0..3 {
            for i in 0..4 {
                m.points.push(DVec2::new(i as f64, j as f64));
                let interior = (1..3).contains(&i) && j == 1;
                m.tags.push(if interior {
                    PointTag::INTERIOR
                } else {
                    PointTag::INTERIOR.with_side(Side::Left)
                });
            }
        }
        for j in 0..2u32 {
            for i in 0..3u32 {
                let v = j * 4 + i;
                m.quads.push([v, v + 1, v + 5, v + 4]);
            }
        }
        let around = crate::topology::PointQuads::new(&m);
        let full = m.scan_edges(&around);
        let tagged = m.scan_tagged_boundary(&around);
        assert_eq!(full.boundary.len(), 10);
        assert_eq!(tagged.boundary, full.boundary);
        assert_eq!((full.repeated, tagged.repeated), (Some(false), None));
        // An interior point tagged boundary changes nothing; a boundary
        // point tagged interior hides its edges (the check catches that).
        m.tags[5] = PointTag::INTERIOR.with_side(Side::Left);
        assert_eq!(m.scan_tagged_boundary(&around).boundary, full.boundary);
        m.tags[0] = PointTag::INTERIOR;
        assert_eq!(m.scan_tagged_boundary(&around).boundary.len(), 9);
    }

    #[test]
    fn defects_are_named() {
        let mut m = two_quads();
        m.quads[1] = [1, 4, 5, 2];
        assert!(matches!(
            m.sanity_check(),
            Err(MeshDefect::Inverted { quad: 1, .. })
        ));
        let mut m = two_quads();
        m.quads.push([0, 1, 4, 3]);
        assert!(matches!(
            m.sanity_check(),
            Err(MeshDefect::EdgeSameDirection { count: 2, .. })
        ));
        let mut m = two_quads();
        m.points.push(DVec2::new(5.0, 5.0));
        m.tags.push(PointTag::INTERIOR);
        assert!(matches!(
            m.sanity_check(),
            Err(MeshDefect::UnusedPoint { point: 6 })
        ));
        let mut m = two_quads();
        m.tags[4] = PointTag::INTERIOR;
        assert!(matches!(
            m.sanity_check(),
            Err(MeshDefect::UntaggedBoundary { point: 4 })
        ));
        let mut m = two_quads();
        m.quads[0] = [0, 1, 1, 3];
        assert!(matches!(
            m.sanity_check(),
            Err(MeshDefect::RepeatedPoint { quad: 0, point: 1 })
        ));
        let mut m = two_quads();
        m.points[5] = m.points[2] + DVec2::new(0.0, 1e-9);
        assert!(matches!(
            m.sanity_check(),
            Err(MeshDefect::Collapsed { quad: 1, .. })
        ));
        let mut m = two_quads();
        m.points[5].x = f64::NAN;
        assert!(matches!(
            m.sanity_check(),
            Err(MeshDefect::NonFinite { point: 5 })
        ));
    }

    /// Two unit squares apart, and two that touch at one corner only.
    #[test]
    fn loops_are_counted_and_a_pinch_is_an_open_boundary() {
        let square = |x0: f64, y0: f64| {
            [(0., 0.), (1., 0.), (1., 1.), (0., 1.)].map(|(x, y)| DVec2::new(x0 + x, y0 + y))
        };
        let boundary = PointTag {
            frame: 1,
            wall: false,
        };
        let apart = QuadMesh {
            points: [square(0.0, 0.0), square(3.0, 0.0)].concat(),
            tags: vec![boundary; 8],
            quads: vec![[0, 1, 2, 3], [4, 5, 6, 7]],
        };
        let r = apart.sanity_check().expect("valid");
        assert_eq!((r.boundary_edges, r.boundary_loops), (8, 2));
        // The second square's first corner is the first's third (point 2).
        let mut points = square(0.0, 0.0).to_vec();
        points.extend(&square(1.0, 1.0)[1..]);
        let pinched = QuadMesh {
            points,
            tags: vec![boundary; 7],
            quads: vec![[0, 1, 2, 3], [2, 4, 5, 6]],
        };
        assert_eq!(
            pinched.sanity_check().err(),
            Some(MeshDefect::OpenBoundary {
                point: 2,
                out: 2,
                into: 2
            })
        );
    }
}
