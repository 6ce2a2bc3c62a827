//! The edges one refinement step splits, found by index arrays: which
//! quads use each, and which of them creates its points.

use super::{pattern, Pattern};
use rayon::prelude::*;
use std::sync::atomic::AtomicU32;

/// The edges one refinement splits: each edge with a marked end on a quad
/// that a template replaces, keyed by its ends (smaller id first). Sorted
/// and indexed by the smaller end, an index array instead of a hash map:
/// a point has a handful of such edges, so a lookup reads one short run.
pub(super) struct SplitEdges {
    /// `first[a]..first[a + 1]`: the entries whose smaller end is a.
    pub(super) first: Vec<u32>,
    /// The larger end of each entry.
    pub(super) other: Vec<u32>,
    /// Refined quads using the edge (at most 255): 1 means a boundary edge.
    pub(super) uses: Vec<u8>,
    /// The lowest quad whose template splits the edge: the one the serial
    /// order had create the edge's points (`u32::MAX` if none does).
    pub(super) owner: Vec<u32>,
    /// The point one third from the smaller / larger end, once its owner
    /// created it. Each slot is written by its owner alone, in the point
    /// pass, and read in the quad pass after it: relaxed atomics, plain
    /// loads and stores on x86.
    pub(super) near: Vec<[AtomicU32; 2]>,
}

impl SplitEdges {
    /// From one `(packed_key, quad)` per use of an edge by a refined quad,
    /// `quad` being `u32::MAX` for a quad left whole (see `edge_uses`).
    pub(super) fn new(points: usize, mut uses: Vec<(u64, u32)>) -> Self {
        // Integers: any sort gives the same order.
        uses.par_sort_unstable();
        let mut first = vec![0u32; points + 1];
        let (mut other, mut counts, mut owner) = (Vec::new(), Vec::new(), Vec::new());
        for run in uses.chunk_by(|x, y| x.0 == y.0) {
            let (a, b) = ((run[0].0 >> 32) as usize, run[0].0 as u32);
            first[a + 1] += 1;
            other.push(b);
            counts.push(run.len().min(u8::MAX as usize) as u8);
            owner.push(run[0].1);
        }
        for a in 0..points {
            first[a + 1] += first[a];
        }
        let near = (0..other.len())
            .map(|_| [AtomicU32::new(u32::MAX), AtomicU32::new(u32::MAX)])
            .collect();
        SplitEdges {
            first,
            other,
            uses: counts,
            owner,
            near,
        }
    }

    /// The entry of edge `key(a, b)`, if it is split.
    pub(super) fn find(&self, (lo, hi): (u32, u32)) -> Option<usize> {
        let run = self.first[lo as usize] as usize..self.first[lo as usize + 1] as usize;
        let at = self.other[run.clone()].iter().position(|&o| o == hi)?;
        Some(run.start + at)
    }
}

/// The quads with a mark (after closure, those a template replaces, and
/// any left whole with two diagonal marks), ascending, in parallel.
pub(super) fn marked_quads(quads: &[[u32; 4]], marks: &[bool]) -> Vec<u32> {
    (0..quads.len() as u32)
        .into_par_iter()
        .filter(|&q| quads[q as usize].iter().any(|&v| marks[v as usize]))
        .collect()
}

/// One `(packed_key, quad)` per edge with a marked end of every marked
/// quad; `quad` is `u32::MAX` for a quad that keeps two diagonal marks
/// (left whole: it uses the edge but creates no point).
pub(super) fn edge_uses(quads: &[[u32; 4]], marked: &[u32], marks: &[bool]) -> Vec<(u64, u32)> {
    marked
        .par_iter()
        .flat_map_iter(|&q| {
            let c = &quads[q as usize];
            let user = match pattern(c, marks) {
                Pattern::Open => u32::MAX,
                _ => q,
            };
            (0..4).filter_map(move |k| {
                let (a, b) = (c[k], c[(k + 1) % 4]);
                (marks[a as usize] || marks[b as usize]).then(|| (packed_key(a, b), user))
            })
        })
        .collect()
}

/// An edge's ends, the smaller id first (either direction gives it).
pub(super) fn key(a: u32, b: u32) -> (u32, u32) {
    (a.min(b), a.max(b))
}

/// `key(a, b)` as one sortable integer: `(smaller << 32) | larger`.
pub(super) fn packed_key(a: u32, b: u32) -> u64 {
    let (lo, hi) = key(a, b);
    u64::from(lo) << 32 | u64::from(hi)
}
