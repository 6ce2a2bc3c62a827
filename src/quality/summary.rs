//! The whole-mesh statistics and histograms of all metrics in two passes
//! over the cells instead of two per metric and two per histogram: a mesh
//! of millions of cells is hundreds of megabytes of metrics, and reading
//! them two dozen times cost more than computing them. The first pass
//! (sums and extremes) is added up while `PerCell::compute_summed` fills
//! the columns, so only the second (deviations and histogram bins) reads
//! them back; each chunk of cells reads its part of every column in turn,
//! while it is in cache.
//!
//! The arithmetic is that of `stats_with` and `histogram_with`, chunk for
//! chunk and in the same order, so the figures are bit-identical to theirs
//! (and independent of the thread count).

use super::{Histogram, Metric, PerCell, Stats, REDUCTION_CHUNK};
use rayon::prelude::*;

const METRICS: usize = Metric::ALL.len();
/// The paper's metrics, the first four of [`Metric::ALL`], get histograms.
const HISTOGRAMS: usize = 4;

/// Statistics of every metric, in [`Metric::ALL`] order, and histograms of
/// the paper's four.
pub(super) struct Summary {
    pub stats: [Stats; METRICS],
    pub histograms: [Histogram; HISTOGRAMS],
}

/// Sum, minimum and maximum of one metric over a chunk, and the extremes
/// of its finite values (the histogram's range).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct FirstPass {
    sum: f64,
    lo: f64,
    hi: f64,
    finite_lo: f64,
    finite_hi: f64,
}

impl FirstPass {
    pub(super) const EMPTY: FirstPass = FirstPass {
        sum: 0.0,
        lo: f64::INFINITY,
        hi: f64::NEG_INFINITY,
        finite_lo: f64::INFINITY,
        finite_hi: f64::NEG_INFINITY,
    };

    /// Takes the next value of the chunk.
    #[inline]
    pub(super) fn add(&mut self, x: f64) {
        self.sum += x;
        self.lo = self.lo.min(x);
        self.hi = self.hi.max(x);
        if x.is_finite() {
            self.finite_lo = self.finite_lo.min(x);
            self.finite_hi = self.finite_hi.max(x);
        }
    }
}

/// The first pass of every metric, per chunk of `REDUCTION_CHUNK` cells.
pub(super) type ChunkSums = Vec<[FirstPass; METRICS]>;

/// The first pass read off the columns, chunk by chunk, each metric's
/// values in cell order: what `PerCell::compute_summed` adds up as it
/// fills them, and the tests' reference for it.
#[cfg(test)]
pub(super) fn first_pass(per_cell: &PerCell) -> ChunkSums {
    let n = per_cell.len();
    let range = |c: usize| c * REDUCTION_CHUNK..((c + 1) * REDUCTION_CHUNK).min(n);
    (0..n.div_ceil(REDUCTION_CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut acc = [FirstPass::EMPTY; METRICS];
            for (a, m) in acc.iter_mut().zip(Metric::ALL) {
                for &x in &per_cell.column(m)[range(c)] {
                    a.add(x);
                }
            }
            acc
        })
        .collect()
}

#[cfg(test)]
pub(super) fn summarize(per_cell: &PerCell, bins: usize) -> Summary {
    summarize_with(per_cell, &first_pass(per_cell), bins)
}

/// [`summarize`] with the first pass at hand.
pub(super) fn summarize_with(per_cell: &PerCell, first: &ChunkSums, bins: usize) -> Summary {
    let n = per_cell.len();
    let chunks = n.div_ceil(REDUCTION_CHUNK);
    let range = |c: usize| c * REDUCTION_CHUNK..((c + 1) * REDUCTION_CHUNK).min(n);
    let chunk = |c: usize, m: Metric| &per_cell.column(m)[range(c)];
    let mut total = [FirstPass::EMPTY; METRICS];
    for acc in first {
        for (t, a) in total.iter_mut().zip(acc) {
            t.sum += a.sum;
            t.lo = t.lo.min(a.lo);
            t.hi = t.hi.max(a.hi);
            t.finite_lo = t.finite_lo.min(a.finite_lo);
            t.finite_hi = t.finite_hi.max(a.finite_hi);
        }
    }
    let avg = total.map(|t| t.sum / n.max(1) as f64);
    let ranges: [Option<(f64, f64)>; HISTOGRAMS] = std::array::from_fn(|k| {
        let (lo, hi) = (total[k].finite_lo, total[k].finite_hi);
        if bins == 0 || n == 0 || lo > hi {
            None
        } else if hi > lo {
            Some((lo, hi))
        } else {
            Some((lo - 0.5, hi + 0.5))
        }
    });
    let second: Vec<([f64; METRICS], Vec<u64>)> = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut ss = [0.0; METRICS];
            let mut counts = vec![0u64; HISTOGRAMS * bins];
            for (k, m) in Metric::ALL.into_iter().enumerate() {
                for &x in chunk(c, m) {
                    let d = x - avg[k];
                    ss[k] += d * d;
                    if let Some(Some((lo, hi))) = ranges.get(k) {
                        if x.is_finite() {
                            counts[k * bins + bin_of(x, *lo, hi - lo, bins)] += 1;
                        }
                    }
                }
            }
            (ss, counts)
        })
        .collect();
    let mut ss = [0.0; METRICS];
    let mut counts = vec![0u64; HISTOGRAMS * bins];
    for (s, c) in &second {
        for (t, x) in ss.iter_mut().zip(s) {
            *t += x;
        }
        for (t, x) in counts.iter_mut().zip(c) {
            *t += x;
        }
    }
    let stats = std::array::from_fn(|k| finish(n, total[k].lo, total[k].hi, avg[k], ss[k]));
    let histograms = std::array::from_fn(|k| match ranges[k] {
        None => Histogram {
            edges: Vec::new(),
            counts: Vec::new(),
        },
        Some((lo, hi)) => Histogram {
            edges: super::bin_edges(lo, hi, bins),
            counts: counts[k * bins..(k + 1) * bins].to_vec(),
        },
    });
    Summary { stats, histograms }
}

/// The bin of a finite x in `bins` bins of `width / bins` from `lo`: the
/// floor of its position, clamped to the bins. The cast is that floor:
/// it truncates towards zero, which is the floor from 0 up, and it
/// saturates, to 0 below (and for NaN) and to `usize::MAX` above. (An
/// explicit `floor` is a call into the maths library on baseline x86-64,
/// once per value of four metrics.)
pub(super) fn bin_of(x: f64, lo: f64, width: f64, bins: usize) -> usize {
    (((x - lo) / width * bins as f64) as usize).min(bins - 1)
}

/// The statistics from n, the extremes, the mean and the sum of squared
/// deviations (zeros for no value, NaN when every value was NaN).
pub(super) fn finish(n: usize, lo: f64, hi: f64, avg: f64, ss: f64) -> Stats {
    if n == 0 {
        return Stats {
            avg: 0.0,
            std: 0.0,
            max: 0.0,
            min: 0.0,
        };
    }
    if lo > hi {
        // Every value was NaN.
        return Stats {
            avg: f64::NAN,
            std: f64::NAN,
            max: f64::NAN,
            min: f64::NAN,
        };
    }
    Stats {
        avg,
        std: (ss / n as f64).sqrt(),
        max: hi,
        min: lo,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quality::{histogram_with, metric_stats, quad_quality};
    use glam::DVec2;
    use proptest::prelude::*;

    fn same(a: &Stats, b: &Stats) -> bool {
        let eq = |x: f64, y: f64| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan());
        eq(a.avg, b.avg) && eq(a.std, b.std) && eq(a.min, b.min) && eq(a.max, b.max)
    }

    fn bits(f: &FirstPass) -> [u64; 5] {
        [f.sum, f.lo, f.hi, f.finite_lo, f.finite_hi].map(f64::to_bits)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        /// The sums made while the columns fill are those of reading the
        /// columns afterwards, bit for bit, over several chunks and with
        /// collapsed quads (infinite and zero metrics) among the cells.
        #[test]
        fn the_fused_first_pass_is_the_columns_own(
            cells in proptest::collection::vec(
                proptest::array::uniform8(prop_oneof![-3.0f64..3.0, Just(0.0)]), 1..40_000),
        ) {
            let quad = |i: usize| {
                let c = &cells[i];
                quad_quality([
                    DVec2::new(c[0], c[1]),
                    DVec2::new(c[2], c[3]),
                    DVec2::new(c[4], c[5]),
                    DVec2::new(c[6], c[7]),
                ])
            };
            let (per_cell, fused) = PerCell::compute_summed(cells.len(), quad);
            let read = first_pass(&per_cell);
            prop_assert_eq!(fused.len(), read.len());
            for (f, r) in fused.iter().zip(&read) {
                for (a, b) in f.iter().zip(r) {
                    prop_assert_eq!(bits(a), bits(b));
                }
            }
        }
    }

    /// The floor and clamp `bin_of` stood for before it cast instead.
    fn bin_by_floor(x: f64, lo: f64, width: f64, bins: usize) -> usize {
        let t = ((x - lo) / width * bins as f64).floor();
        if t < 0.0 {
            0
        } else {
            (t as usize).min(bins - 1)
        }
    }

    proptest! {
        /// The cast bins every value as the floor did: inside, on the
        /// bin edges, below and above the range, and for the non-finite.
        #[test]
        fn the_cast_bins_as_the_floor_did(
            x in prop_oneof![
                -2.0f64..3.0,
                (0i32..=40).prop_map(|k| f64::from(k) / 20.0),
                Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY),
                Just(-0.0), Just(1e300), Just(-1e-300),
            ],
            bins in 1usize..25,
        ) {
            prop_assert_eq!(bin_of(x, 0.0, 2.0, bins), bin_by_floor(x, 0.0, 2.0, bins));
        }
    }

    proptest! {
        /// Bit for bit what the per-metric reductions give, over more than
        /// one chunk, with degenerate (collapsed) quads among the cells.
        #[test]
        fn matches_the_per_metric_reductions(
            cells in proptest::collection::vec(
                proptest::array::uniform8(-3.0f64..3.0), 1..40_000),
            bins in 0usize..25,
        ) {
            let per_cell: PerCell = cells
                .iter()
                .map(|c| quad_quality([
                    DVec2::new(c[0], c[1]),
                    DVec2::new(c[2], c[3]),
                    DVec2::new(c[4], c[5]),
                    DVec2::new(c[6], c[7]),
                ]))
                .collect();
            let s = summarize(&per_cell, bins);
            for (k, m) in Metric::ALL.into_iter().enumerate() {
                prop_assert!(same(&s.stats[k], &metric_stats(&per_cell, m)), "{m:?}");
                if k < HISTOGRAMS {
                    let h = histogram_with(per_cell.len(), |i| per_cell.column(m)[i], bins);
                    prop_assert_eq!(&s.histograms[k].edges, &h.edges);
                    prop_assert_eq!(&s.histograms[k].counts, &h.counts);
                }
            }
        }
    }
}
