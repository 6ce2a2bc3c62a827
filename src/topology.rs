//! Adjacency helpers shared by the stages: point → quads (CSR) and the
//! boundary loops with each boundary point's predecessor and successor.

use crate::mesh::{BoundaryEdge, EdgeScan, QuadMesh};

/// Point → incident quads, compressed rows.
pub struct PointQuads {
    offsets: Vec<u32>,
    quads: Vec<u32>,
}

impl PointQuads {
    /// The map, built in parallel over ranges of points: each range counts
    /// and then fills its own rows from one pass over all quads in order,
    /// so every row lists its quads ascending (a quad with a point twice,
    /// twice), whatever the number of ranges. Serial, the build was the
    /// run's longest stretch on one core (0.3 s at 4.6M quads over its
    /// builds); each range reads all the quads but writes only its rows.
    pub fn new(mesh: &QuadMesh) -> Self {
        Self::of_quads(mesh.points.len(), &mesh.quads)
    }

    /// [`PointQuads::new`] for `quads` over `n` points (corners at `n` or
    /// past it are left out).
    pub fn of_quads(n: usize, quads: &[[u32; 4]]) -> Self {
        use rayon::prelude::*;
        let ranges = rayon::current_num_threads().clamp(1, 64);
        let rows = n.div_ceil(ranges).max(1);
        let mut offsets = vec![0u32; n + 1];
        // Counts, each range into its own rows (shifted by one: offsets[v + 1]).
        offsets[1..]
            .par_chunks_mut(rows)
            .enumerate()
            .for_each(|(r, counts)| {
                let first = r * rows;
                for c in quads {
                    for &v in c {
                        if let Some(k) = (v as usize).checked_sub(first) {
                            if let Some(count) = counts.get_mut(k) {
                                *count += 1;
                            }
                        }
                    }
                }
            });
        for i in 0..n {
            offsets[i + 1] += offsets[i];
        }
        let mut listed = vec![0u32; offsets[n] as usize];
        // Each range's rows are one contiguous run of `listed`.
        let mut runs: Vec<(usize, &mut [u32])> = Vec::with_capacity(ranges);
        let mut rest: &mut [u32] = &mut listed;
        for r in 0..n.div_ceil(rows) {
            let (first, last) = (r * rows, ((r + 1) * rows).min(n));
            let len = (offsets[last] - offsets[first]) as usize;
            let (run, tail) = rest.split_at_mut(len);
            runs.push((first, run));
            rest = tail;
        }
        let offsets_ref = &offsets;
        runs.into_par_iter().for_each(|(first, run)| {
            let last = (first + rows).min(n);
            let base = offsets_ref[first];
            let mut fill: Vec<u32> = offsets_ref[first..last].iter().map(|&o| o - base).collect();
            for (q, c) in quads.iter().enumerate() {
                for &v in c {
                    if let Some(k) = (v as usize).checked_sub(first) {
                        if let Some(slot) = fill.get_mut(k) {
                            run[*slot as usize] = q as u32;
                            *slot += 1;
                        }
                    }
                }
            }
        });
        PointQuads {
            offsets,
            quads: listed,
        }
    }

    /// Points the map has rows for.
    pub fn points(&self) -> usize {
        self.offsets.len() - 1
    }

    pub fn of(&self, v: u32) -> &[u32] {
        &self.quads[self.offsets[v as usize] as usize..self.offsets[v as usize + 1] as usize]
    }

    /// The corner ids of v's quads, in this map's order; `quads` the mesh's.
    #[inline]
    pub(crate) fn corner_ids<'a>(
        &'a self,
        quads: &'a [[u32; 4]],
        v: u32,
    ) -> impl Iterator<Item = [u32; 4]> + 'a {
        self.of(v).iter().map(move |&q| quads[q as usize])
    }
}

/// For each boundary point, the previous and next point along its loop
/// (the fluid lies to the left). `u32::MAX` for interior points.
pub struct BoundaryRing {
    pub prev: Vec<u32>,
    pub next: Vec<u32>,
    /// The scan it was built from: the boundary edges a→b in quad order
    /// (see `QuadMesh::boundary_edges`) and the repeated-edge flag, kept
    /// for the sanity check of the same quads.
    scan: EdgeScan,
}

impl BoundaryRing {
    pub fn new(mesh: &QuadMesh) -> Self {
        Self::with(mesh, &PointQuads::new(mesh))
    }

    /// The ring, reusing a point → quads map of the same mesh.
    pub fn with(mesh: &QuadMesh, around: &PointQuads) -> Self {
        Self::of_scan(mesh, mesh.scan_edges(around))
    }

    /// The ring, found among the boundary-tagged points alone (see
    /// `QuadMesh::scan_tagged_boundary`): for a mesh whose tags hold, the
    /// same ring. A check handed it scans the whole mesh again.
    pub fn with_tagged(mesh: &QuadMesh, around: &PointQuads) -> Self {
        Self::of_scan(mesh, mesh.scan_tagged_boundary(around))
    }

    fn of_scan(mesh: &QuadMesh, scan: EdgeScan) -> Self {
        let n = mesh.points.len();
        let mut prev = vec![u32::MAX; n];
        let mut next = vec![u32::MAX; n];
        for e in &scan.boundary {
            let [a, b] = e.nodes;
            next[a as usize] = b;
            prev[b as usize] = a;
        }
        BoundaryRing { prev, next, scan }
    }

    pub fn is_boundary(&self, v: u32) -> bool {
        self.next[v as usize] != u32::MAX
    }

    /// Every boundary edge's start has a previous point and its end a
    /// next one: the edges close into loops.
    pub fn is_closed(&self) -> bool {
        self.edges()
            .all(|[a, b]| self.prev[a as usize] != u32::MAX && self.next[b as usize] != u32::MAX)
    }

    /// Boundary edges a→b (fluid on the left), in quad order.
    pub fn edges(&self) -> impl Iterator<Item = [u32; 2]> + '_ {
        self.scan.boundary.iter().map(|e| e.nodes)
    }

    /// The boundary edges with their quads, in quad order, taken out of
    /// the ring (as [`QuadMesh::boundary_edges`] gives them).
    pub fn into_boundary_edges(self) -> Vec<BoundaryEdge> {
        self.scan.boundary
    }

    pub(crate) fn scan(&self) -> &EdgeScan {
        &self.scan
    }
}

/// Both maps of a mesh whose connectivity a stage does not change.
pub struct Topology {
    pub around: PointQuads,
    pub ring: BoundaryRing,
}

impl Topology {
    pub fn new(mesh: &QuadMesh) -> Self {
        let around = PointQuads::new(mesh);
        let ring = BoundaryRing::with(mesh, &around);
        Topology { around, ring }
    }

    /// The maps, with the ring of [`BoundaryRing::with_tagged`]: for a stage
    /// whose mesh is checked afresh later, not through these maps. Where
    /// the tags miss a boundary point, that ring would not close (a point
    /// after the missed one has no previous point, and a walk of the ring
    /// runs off it): then the ring of the full scan. Meshes whose tags hold
    /// get the tagged ring, so the result is theirs; the one known case of
    /// missing tags (a grid column beyond the image, `level::cells_across`)
    /// panicked the clean-up layer.
    pub fn from_tags(mesh: &QuadMesh) -> Self {
        let around = PointQuads::new(mesh);
        let tagged = BoundaryRing::with_tagged(mesh, &around);
        let ring = if tagged.is_closed() {
            tagged
        } else {
            BoundaryRing::with(mesh, &around)
        };
        Topology { around, ring }
    }
}

/// Marks the points within `rings` quad rings of `seeds` (the seeds included).
/// Each ring spreads in parallel, one of two ways with the same marks: from
/// a small front through the quads around each of its points, or, once the
/// front is large, by one scan over all quads for those with corners on
/// both sides of the marks. The marks are a set, so neither the way nor
/// the order in which a front is found changes them.
pub fn points_within_rings(
    mesh: &QuadMesh,
    around: &PointQuads,
    seeds: &[u32],
    rings: usize,
) -> Vec<bool> {
    marks_and_list(mesh, around, (seeds, rings), false).0
}

/// [`points_within_rings`], with the marked points listed too, ascending:
/// a caller that works on a few thousand of millions of points reads the
/// list rather than the marks.
pub fn points_within_rings_listed(
    mesh: &QuadMesh,
    around: &PointQuads,
    seeds: &[u32],
    rings: usize,
) -> (Vec<bool>, Vec<u32>) {
    marks_and_list(mesh, around, (seeds, rings), true)
}

/// The marks of [`points_within_rings`], and with `list` their list
/// (else empty: the smoother's wide fronts need no list or sort).
fn marks_and_list(
    mesh: &QuadMesh,
    around: &PointQuads,
    (seeds, rings): (&[u32], usize),
    list: bool,
) -> (Vec<bool>, Vec<u32>) {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicBool, Ordering};
    let on: Vec<AtomicBool> = (0..mesh.points.len())
        .into_par_iter()
        .map(|_| AtomicBool::new(false))
        .collect();
    // A point joins the front once: the first to set its mark takes it.
    // Most visits find the mark set (each point is reached through every
    // quad around it), and a plain load answers those without the atomic
    // read-modify-write's exclusive hold on the cache line.
    let join = |v: u32| {
        let mark = &on[v as usize];
        !mark.load(Ordering::Relaxed) && !mark.swap(true, Ordering::Relaxed)
    };
    let marked = |v: u32| on[v as usize].load(Ordering::Relaxed);
    let mut front: Vec<u32> = seeds.par_iter().copied().filter(|&v| join(v)).collect();
    let mut listed = if list { front.clone() } else { Vec::new() };
    for _ in 0..rings {
        if front.len() * FRONT_PER_SCAN < mesh.quads.len() {
            front = joiners_by_pieces(&front, &join, |v| {
                around.corner_ids(&mesh.quads, v).flatten()
            });
        } else {
            // The quads to grow through are found before any point joins,
            // so the scan adds one ring, not more.
            let rim: Vec<u32> = (0..mesh.quads.len() as u32)
                .into_par_iter()
                .filter(|&q| {
                    let c = mesh.quads[q as usize];
                    c.iter().any(|&w| marked(w)) && !c.iter().all(|&w| marked(w))
                })
                .collect();
            front = joiners_by_pieces(&rim, &join, |q| mesh.quads[q as usize]);
        }
        if list {
            listed.extend_from_slice(&front);
        }
    }
    // Which piece of a front takes a point reached twice varies with the
    // threads' timing; the set does not, nor its sorted list.
    listed.par_sort_unstable();
    let marks = on.into_par_iter().map(AtomicBool::into_inner).collect();
    (marks, listed)
}

/// Front points (or rim quads) per piece of a ring's spread.
const FRONT_PIECE: usize = 2048;

/// The points of `items`' `corners` that `join` takes, found in parallel.
/// Each piece of the items lists its joiners in a vector of its own, then
/// the pieces are joined: a flat map's collect chains many small pieces
/// and copies them twice.
fn joiners_by_pieces<I>(
    items: &[u32],
    join: &(impl Fn(u32) -> bool + Sync),
    corners: impl Fn(u32) -> I + Sync,
) -> Vec<u32>
where
    I: IntoIterator<Item = u32>,
{
    use rayon::prelude::*;
    let pieces: Vec<Vec<u32>> = items
        .par_chunks(FRONT_PIECE)
        .map(|piece| {
            let points = piece.iter().flat_map(|&item| corners(item));
            points.filter(|&w| join(w)).collect()
        })
        .collect();
    pieces.concat()
}

/// A front spreads through the quads around its points, about sixteen
/// corner visits a point; a scan reads four marks a quad. Counted in
/// instructions (callgrind, the skyline at 2 m cells), the scan is the
/// cheaper from about a sixteenth as many front points as quads on: the
/// smoother's dense fronts (two rings around every non-square quad) went
/// from 286M to 48M instructions, the layer insertion's eleven rings around
/// the walls from 154M to 103M.
const FRONT_PER_SCAN: usize = 16;

/// How far the boundary turns at boundary point v, degrees (0 on a straight
/// run, 90 at a right-angled corner either way).
pub fn turn_deg(mesh: &QuadMesh, ring: &BoundaryRing, v: u32) -> f64 {
    let p = mesh.points[ring.prev[v as usize] as usize];
    let q = mesh.points[v as usize];
    let w = mesh.points[ring.next[v as usize] as usize];
    let (a, b) = ((q - p).normalize_or_zero(), (w - q).normalize_or_zero());
    a.perp_dot(b).atan2(a.dot(b)).to_degrees().abs()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_boundary_point_the_tags_miss_falls_back_to_the_full_ring() {
        let mut m = crate::mesh::unit_grid(3, |_, _| false);
        let full = Topology::new(&m);
        assert!(Topology::from_tags(&m).ring.is_closed());
        // Point (3, 1), on the right side, loses its frame tag.
        m.tags[7].frame = 0;
        let tagged = BoundaryRing::with_tagged(&m, &PointQuads::new(&m));
        assert!(!tagged.is_closed(), "the tagged ring runs off at (3, 1)");
        let topo = Topology::from_tags(&m);
        assert!(topo.ring.is_closed());
        assert_eq!(topo.ring.prev, full.ring.prev);
        assert_eq!(topo.ring.next, full.ring.next);
    }

    proptest! {
        /// On a grid, k quad rings around a point are the points within
        /// Chebyshev distance k of it.
        #[test]
        fn rings_reach_the_chebyshev_ball(
            // Up to 60 seeds on 144 quads: fronts small and large, so both
            // ways of spreading are taken.
            seeds in proptest::collection::vec((0usize..13, 0usize..13), 0..60),
            rings in 0usize..5,
        ) {
            let m = crate::mesh::unit_grid(12, |_, _| false);
            let ids: Vec<u32> = seeds.iter().map(|&(i, j)| (j * 13 + i) as u32).collect();
            let on = points_within_rings(&m, &PointQuads::new(&m), &ids, rings);
            for (v, &marked) in on.iter().enumerate() {
                let (i, j) = (v % 13, v / 13);
                let near = seeds.iter().any(|&(a, b)| i.abs_diff(a).max(j.abs_diff(b)) <= rings);
                prop_assert_eq!(marked, near, "point ({}, {})", i, j);
            }
        }

        /// Fronts of more than one piece, both ways: eleven rows of a
        /// 200 × 200 grid are a front of 2,211 points (spread through their
        /// quads), and their rings a front large enough for the scan.
        #[test]
        fn rings_of_a_front_of_many_pieces_reach_the_chebyshev_ball(
            first_row in 0usize..190,
            rings in 1usize..4,
        ) {
            let n = 201;
            let m = crate::mesh::unit_grid(n - 1, |_, _| false);
            let rows = first_row..first_row + 11;
            let ids: Vec<u32> = rows.clone().flat_map(|j| (0..n).map(move |i| (j * n + i) as u32)).collect();
            prop_assert!(ids.len() > FRONT_PIECE && ids.len() * FRONT_PER_SCAN < m.quads.len());
            let on = points_within_rings(&m, &PointQuads::new(&m), &ids, rings);
            for (v, &marked) in on.iter().enumerate() {
                let j = v / n;
                let near = j + rings >= rows.start && j <= rows.end - 1 + rings;
                prop_assert_eq!(marked, near, "row {}", j);
            }
        }

        /// The parallel build lists, for every point, the quads that have
        /// it as a corner, ascending and once per corner, as one serial
        /// pass over the quads does; on 1, 2, 3 and 5 threads (ranges of
        /// every size, the last one short or empty).
        #[test]
        fn the_point_quads_are_those_of_a_serial_pass(
            points in 1usize..40,
            corners in proptest::collection::vec(0u32..40, 0..160),
        ) {
            let quads: Vec<[u32; 4]> = corners
                .chunks_exact(4)
                .map(|c| [c[0], c[1], c[2], c[3]].map(|v| v % points as u32))
                .collect();
            let mesh = QuadMesh {
                points: vec![glam::DVec2::ZERO; points],
                tags: vec![crate::mesh::PointTag::INTERIOR; points],
                quads,
            };
            let mut expected = vec![Vec::new(); points];
            for (q, c) in mesh.quads.iter().enumerate() {
                for &v in c {
                    expected[v as usize].push(q as u32);
                }
            }
            for threads in [1, 2, 3, 5] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let around = pool.install(|| PointQuads::new(&mesh));
                for (v, want) in expected.iter().enumerate() {
                    prop_assert_eq!(around.of(v as u32), want.as_slice(), "point {} on {} threads", v, threads);
                }
            }
        }
    }
}
