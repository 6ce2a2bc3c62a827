//! The metrics of every quad, stored one column per metric.
//!
//! The columns are what `mesh.vtu` writes as cell data, so the run hands
//! them to the writers' model as they are. Stored as one record per quad,
//! they had to be copied into columns beside the records: 64 bytes a quad
//! of new pages, at the stage that set most runs' peak memory.

use super::summary::{ChunkSums, FirstPass};
use super::{Metric, QuadQuality, REDUCTION_CHUNK};
use rayon::prelude::*;

/// Quads per chunk of the parallel fill: fixed, so the work is split the
/// same way whatever the thread count (each value is computed alone, so
/// the split never changes a value).
const CHUNK: usize = REDUCTION_CHUNK;

const METRICS: usize = Metric::ALL.len();

/// The metrics of every quad, in quad order: one column per metric, in
/// [`Metric::ALL`] order, all of the same length.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PerCell {
    columns: [Vec<f64>; METRICS],
}

impl PerCell {
    /// The metrics of `n` quads, `quality(i)` giving quad `i`'s, computed
    /// in parallel chunks straight into the columns.
    pub fn compute(n: usize, quality: impl Fn(usize) -> QuadQuality + Sync) -> PerCell {
        Self::compute_summed(n, quality).0
    }

    /// [`PerCell::compute`], also adding up each chunk's first pass of the
    /// statistics as the values are made: the chunks are the statistics'
    /// own (`CHUNK` is `REDUCTION_CHUNK`) and each metric's values are
    /// added in cell order, as the pass over the columns adds them, so the
    /// sums are those to the bit, without reading the columns again.
    pub(super) fn compute_summed(
        n: usize,
        quality: impl Fn(usize) -> QuadQuality + Sync,
    ) -> (PerCell, ChunkSums) {
        let mut columns: [Vec<f64>; METRICS] = std::array::from_fn(|_| vec![0.0; n]);
        // Each chunk of quads gets its part of every column.
        let mut parts: Vec<Vec<&mut [f64]>> = (0..n.div_ceil(CHUNK))
            .map(|_| Vec::with_capacity(METRICS))
            .collect();
        for column in &mut columns {
            for (k, part) in column.chunks_mut(CHUNK).enumerate() {
                parts[k].push(part);
            }
        }
        let sums: ChunkSums = parts
            .into_par_iter()
            .enumerate()
            .map(|(k, mut outs)| {
                let first = k * CHUNK;
                let mut acc = [FirstPass::EMPTY; METRICS];
                for i in 0..outs.first().map_or(0, |o| o.len()) {
                    let q = quality(first + i);
                    for ((out, a), m) in outs.iter_mut().zip(&mut acc).zip(Metric::ALL) {
                        let x = m.of(&q);
                        out[i] = x;
                        a.add(x);
                    }
                }
                acc
            })
            .collect();
        (PerCell { columns }, sums)
    }

    /// Number of quads.
    pub fn len(&self) -> usize {
        self.columns[0].len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// One metric of every quad.
    pub fn column(&self, metric: Metric) -> &[f64] {
        &self.columns[metric as usize]
    }

    /// The metrics of quad `i`, if there is one.
    pub fn get(&self, i: usize) -> Option<QuadQuality> {
        (i < self.len()).then(|| {
            let v = |m: Metric| self.column(m)[i];
            QuadQuality {
                aspect_ratio: v(Metric::AspectRatio),
                skew_angle: v(Metric::SkewAngle),
                scaled_jacobian: v(Metric::ScaledJacobian),
                condition_number: v(Metric::ConditionNumber),
                max_edge_ratio: v(Metric::MaxEdgeRatio),
                skew: v(Metric::Skew),
                verdict_scaled_jacobian: v(Metric::VerdictScaledJacobian),
                verdict_condition: v(Metric::VerdictCondition),
            }
        })
    }

    /// The metrics of each quad in turn.
    pub fn iter(&self) -> impl Iterator<Item = QuadQuality> + '_ {
        (0..self.len()).filter_map(|i| self.get(i))
    }

    /// The columns, in [`Metric::ALL`] order.
    pub fn into_columns(self) -> [Vec<f64>; METRICS] {
        self.columns
    }
}

impl FromIterator<QuadQuality> for PerCell {
    fn from_iter<I: IntoIterator<Item = QuadQuality>>(iter: I) -> Self {
        let mut columns: [Vec<f64>; METRICS] = Default::default();
        for q in iter {
            for (column, m) in columns.iter_mut().zip(Metric::ALL) {
                column.push(m.of(&q));
            }
        }
        PerCell { columns }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(i: usize) -> QuadQuality {
        let x = i as f64;
        QuadQuality {
            aspect_ratio: x,
            skew_angle: x + 0.1,
            scaled_jacobian: x + 0.2,
            condition_number: x + 0.3,
            max_edge_ratio: x + 0.4,
            skew: x + 0.5,
            verdict_scaled_jacobian: x + 0.6,
            verdict_condition: x + 0.7,
        }
    }

    /// The columns, filled chunk by chunk, hold each quad's metrics in
    /// their places, across chunk borders and on 1 and 3 threads.
    #[test]
    fn the_columns_hold_each_quads_metrics() {
        let n = 2 * CHUNK + 5;
        let want: PerCell = (0..n).map(record).collect();
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            let got = pool.install(|| PerCell::compute(n, record));
            assert!(got == want, "{threads} threads");
        }
        assert_eq!(want.len(), n);
        assert_eq!(want.get(CHUNK + 1), Some(record(CHUNK + 1)));
        assert_eq!(want.get(n), None);
        for m in Metric::ALL {
            let column: Vec<f64> = (0..n).map(|i| m.of(&record(i))).collect();
            assert!(want.column(m) == column, "{m:?}");
        }
        assert!(want.iter().eq((0..n).map(record)));
        assert!(PerCell::compute(0, record).is_empty());
        // `column` indexes by the metric's place in `Metric::ALL`.
        for (k, m) in Metric::ALL.into_iter().enumerate() {
            assert_eq!(m as usize, k);
        }
    }
}
