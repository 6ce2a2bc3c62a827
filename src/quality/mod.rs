//! Stage 6: quad quality metrics.
//!
//! Two families of metrics are computed for every quad:
//!
//! * **Paper metrics** — the definitions used by the paper's Table 1 and Table 2
//!   (aspect ratio after Robinson, skew angle between the centre-point lines,
//!   scaled Jacobian and the Frobenius condition number of the corner Jacobians
//!   with normalised edges).
//! * **Verdict metrics** — the definitions of Sandia's Verdict library
//!   (`V_QuadMetric.cpp`), which VTK's `vtkMeshQuality` calls for quads:
//!   `max_edge_ratio`, `skew`, `scaled_jacobian` and `condition`.  These are
//!   reproduced including the degenerate-case conventions of the Verdict that
//!   VTK 9.7 bundles (per-element scaling by the bounding-box diagonal, zero
//!   threshold [`VTK_DBL_MIN`], the `VERDICT_DBL_MAX = 1e30` clamp, the
//!   orientation taken from the quad's centre normal, and the fall-back to
//!   the triangle formulas for a quad whose last two corners coincide), so the
//!   numbers agree with VTK's.  `tests/data/vtk_quad_quality.json` holds VTK's
//!   own numbers for a few hundred quads and `tests/quality.rs` checks them.
//!
//! ## Notation
//! Corners `P0..P3` counter-clockwise; edges `L_k = P_{k+1} − P_k`; principal
//! axes `X1 = P1 + P2 − P0 − P3` and `X2 = P2 + P3 − P0 − P1` (twice the
//! paper's centre-point lines: `X1` joins the midpoint of edge P3P0 to the
//! midpoint of edge P1P2, `X2` joins the midpoint of P0P1 to that of P2P3).
//! The corner value at `P_k` uses the two edges leaving `P_k`,
//! `a = P_{k+1} − P_k` and `b = P_{k−1} − P_k`; its Jacobian is
//! `det[a b] = a × b`, positive for a convex counter-clockwise corner.
//!
//! ## Determinism
//! Per-cell metrics are computed in parallel with rayon, but every reduction
//! (sums for averages and standard deviations, minima, maxima, histogram
//! counts) is done over fixed-size chunks of [`REDUCTION_CHUNK`] cells whose
//! partial results are combined in index order.  The statistics are therefore
//! bit-identical whatever the number of threads.
use crate::mesh::{corner_areas_of, edge_vectors};
use glam::DVec2;
use rayon::prelude::*;
use serde::Serialize;

mod per_cell;
mod summary;

pub use per_cell::PerCell;

/// Verdict's `VERDICT_DBL_MAX`: the value returned for an undefined metric that
/// would be infinite (e.g. the condition number of a degenerate corner), and
/// the clamp applied to every metric.  Kept finite so that JSON stays valid.
pub const METRIC_MAX: f64 = 1.0e30;

/// Underflow guard of the paper metrics: edge lengths and sines below this
/// count as zero.  (The Verdict metrics use [`VTK_DBL_MIN`] instead.)
pub const METRIC_MIN: f64 = 1.0e-30;

/// Number of cells per chunk in the deterministic reductions, which are
/// also the pieces of the parallel pass. Small enough that a mesh of 10⁴
/// quads splits into pieces for both threads: at 16,384 the Reichstag's
/// 17,897 quads at 1.6 m cells were two chunks, one of them a tenth of the
/// other, so the stage ran as if on one thread (2.7 → 1.8 ms at 4,096).
/// The chunks fix the order of the sums, so changing this changes the last
/// bits of the averages and deviations (by about 1e-13), never a cell's
/// value, nor a minimum or a maximum (up to the sign of a zero minimum;
/// either way the same whatever the thread count).
pub const REDUCTION_CHUNK: usize = 4096;

/// Quality of one quad: the paper's metrics and Verdict's (VTK's) metrics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct QuadQuality {
    /// Robinson's aspect ratio as the paper reports it:
    /// `min(|X1|, |X2|) / max(|X1|, |X2|)`, in `[0, 1]`; 1 is ideal.
    /// It is the inverse of Verdict's `max_edge_ratio`; 0 if an axis vanishes.
    pub aspect_ratio: f64,
    /// The paper's skew angle in degrees, in `[0, 180]`; 90 is ideal:
    /// `acos(X̂1 · X̂2)` with the *signed* dot product.  For a parallelogram it
    /// equals the interior angle at `P0` (and `P2`), so both acute (< 90) and
    /// obtuse (> 90) skew show up, as in the paper's range 26°–150°.
    /// Relabelling the corners cyclically by one maps α to 180 − α.
    /// 90 (Verdict's convention of "no skew") if an axis vanishes.
    pub skew_angle: f64,
    /// The paper's scaled Jacobian: the minimum over the four corners of
    /// `det[â b̂]`, the sine of the corner angle (dimensionless, `[-1, 1]`,
    /// 1 ideal, < 0 inverted).  A corner with a vanishing edge counts as 0.
    /// Orientation is taken as given (counter-clockwise positive).
    pub scaled_jacobian: f64,
    /// The paper's condition number: the maximum over corners of the Frobenius
    /// condition number of `J = [â b̂]` with normalised edges, normalised so
    /// that its ideal is 1: `κ = |J|_F |J⁻¹|_F / 2 = (1 + 1) / (2 sin θ) = 1/sin θ`.
    /// Dimensionless, `[1, ∞)`; [`METRIC_MAX`] if a corner has `sin θ ≤ 0`.
    /// For a valid quad it is `1 / scaled_jacobian`.
    pub condition_number: f64,
    /// Verdict/VTK `QuadMaxEdgeRatio`: `max(|X1|/|X2|, |X2|/|X1|)`, `[1, ∞)`,
    /// 1 ideal; [`METRIC_MAX`] if an axis is degenerate (see [`verdict`]).
    pub max_edge_ratio: f64,
    /// Verdict/VTK `QuadSkew`: `|X̂1 · X̂2|`, `[0, 1]`, 0 ideal; 0 if an axis vanishes.
    pub skew: f64,
    /// Verdict/VTK `QuadScaledJacobian`: minimum over corners of the corner area
    /// (relative to the quad's centre normal, so independent of orientation)
    /// divided by the two edge lengths; `[-1, 1]`, 1 ideal.
    pub verdict_scaled_jacobian: f64,
    /// Verdict/VTK `QuadCondition`: maximum over corners of
    /// `(|a|² + |b|²) / (2 · corner area)` with un-normalised edges, `[1, ∞)`,
    /// 1 ideal; [`METRIC_MAX`] if a corner area is degenerate or negative
    /// (see [`verdict`]).
    pub verdict_condition: f64,
}

/// One metric of [`QuadQuality`], for generic statistics, histograms and
/// output arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// [`QuadQuality::aspect_ratio`]
    AspectRatio,
    /// [`QuadQuality::skew_angle`]
    SkewAngle,
    /// [`QuadQuality::scaled_jacobian`]
    ScaledJacobian,
    /// [`QuadQuality::condition_number`]
    ConditionNumber,
    /// [`QuadQuality::max_edge_ratio`]
    MaxEdgeRatio,
    /// [`QuadQuality::skew`]
    Skew,
    /// [`QuadQuality::verdict_scaled_jacobian`]
    VerdictScaledJacobian,
    /// [`QuadQuality::verdict_condition`]
    VerdictCondition,
}

impl Metric {
    /// All metrics, paper ones first.
    pub const ALL: [Metric; 8] = [
        Metric::AspectRatio,
        Metric::SkewAngle,
        Metric::ScaledJacobian,
        Metric::ConditionNumber,
        Metric::MaxEdgeRatio,
        Metric::Skew,
        Metric::VerdictScaledJacobian,
        Metric::VerdictCondition,
    ];

    /// The value of this metric for one cell.
    pub fn of(self, q: &QuadQuality) -> f64 {
        match self {
            Metric::AspectRatio => q.aspect_ratio,
            Metric::SkewAngle => q.skew_angle,
            Metric::ScaledJacobian => q.scaled_jacobian,
            Metric::ConditionNumber => q.condition_number,
            Metric::MaxEdgeRatio => q.max_edge_ratio,
            Metric::Skew => q.skew,
            Metric::VerdictScaledJacobian => q.verdict_scaled_jacobian,
            Metric::VerdictCondition => q.verdict_condition,
        }
    }

    /// Name of the cell-data array holding this metric in `mesh.vtu`
    /// (what `scripts/check_quality.py` reads).
    pub fn array_name(self) -> &'static str {
        match self {
            Metric::AspectRatio => "aspect_ratio",
            Metric::SkewAngle => "skew_angle",
            Metric::ScaledJacobian => "scaled_jacobian",
            Metric::ConditionNumber => "condition_number",
            Metric::MaxEdgeRatio => "verdict_max_edge_ratio",
            Metric::Skew => "verdict_skew",
            Metric::VerdictScaledJacobian => "verdict_scaled_jacobian",
            Metric::VerdictCondition => "verdict_condition",
        }
    }
}

/// Options of the quality stage.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QualityOptions {
    /// Number of equal-width bins of each histogram, spanning the metric's
    /// observed `[min, max]`.  Default 20; 0 disables histograms.
    pub histogram_bins: usize,
}

impl Default for QualityOptions {
    fn default() -> Self {
        QualityOptions { histogram_bins: 20 }
    }
}

/// Summary statistics of one metric over a set of cells.
///
/// An empty set gives all zeros.  `std` is the population standard deviation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stats {
    /// Arithmetic mean (unit of the metric).
    pub avg: f64,
    /// Population standard deviation, `sqrt(Σ(x − avg)² / n)` (unit of the metric).
    pub std: f64,
    /// Largest value.
    pub max: f64,
    /// Smallest value.
    pub min: f64,
}

/// A histogram with equal-width bins.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Histogram {
    /// Bin edges, `counts.len() + 1` of them, increasing (unit of the metric).
    /// Bin `i` is `[edges[i], edges[i+1])`; the last bin also holds its upper edge.
    pub edges: Vec<f64>,
    /// Number of cells in each bin (NaN values are not counted).
    pub counts: Vec<u64>,
}

/// Statistics of the paper's metrics (report.json `quality`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperStats {
    /// Of [`QuadQuality::aspect_ratio`] (dimensionless).
    pub aspect_ratio: Stats,
    /// Of [`QuadQuality::skew_angle`] (degrees).
    pub skew_angle: Stats,
    /// Of [`QuadQuality::scaled_jacobian`] (dimensionless).
    pub scaled_jacobian: Stats,
    /// Of [`QuadQuality::condition_number`] (dimensionless).
    pub condition_number: Stats,
}

/// Statistics of Verdict's (VTK's) metrics (report.json `quality_verdict`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VerdictStats {
    /// Of [`QuadQuality::max_edge_ratio`] (dimensionless).
    pub max_edge_ratio: Stats,
    /// Of [`QuadQuality::skew`] (dimensionless).
    pub skew: Stats,
    /// Of [`QuadQuality::verdict_scaled_jacobian`] (dimensionless).
    pub scaled_jacobian: Stats,
    /// Of [`QuadQuality::verdict_condition`] (dimensionless).
    pub condition: Stats,
}

/// Histograms of the paper's metrics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Histograms {
    /// Of [`QuadQuality::aspect_ratio`].
    pub aspect_ratio: Histogram,
    /// Of [`QuadQuality::skew_angle`] (degrees).
    pub skew_angle: Histogram,
    /// Of [`QuadQuality::scaled_jacobian`].
    pub scaled_jacobian: Histogram,
    /// Of [`QuadQuality::condition_number`].
    pub condition_number: Histogram,
}

/// Quality of a whole mesh.
///
/// Serialised (serde) as `{ "cells", "inverted_cells", "quality": {…},
/// "quality_verdict": {…}, "vertex_scaled_jacobian_min", "histograms": {…} }`;
/// the per-cell and per-vertex vectors are not serialised.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QualityReport {
    /// Metrics of every quad, in the order of the input quads.
    #[serde(skip)]
    pub per_cell: PerCell,
    /// The paper's per-vertex scaled Jacobian (Eq. 2), see [`vertex_scaled_jacobian`].
    #[serde(skip)]
    pub vertex_scaled_jacobian: Vec<f64>,
    /// Number of quads.
    pub cells: usize,
    /// Number of quads whose paper scaled Jacobian is negative (inverted corner).
    pub inverted_cells: usize,
    /// Statistics of the paper's metrics (JSON key `quality`).
    #[serde(rename = "quality")]
    pub paper: PaperStats,
    /// Statistics of Verdict's metrics (JSON key `quality_verdict`).
    #[serde(rename = "quality_verdict")]
    pub verdict: VerdictStats,
    /// Minimum of the per-vertex scaled Jacobian over vertices used by a quad
    /// (equals the minimum per-cell paper scaled Jacobian); 0 for an empty mesh.
    pub vertex_scaled_jacobian_min: f64,
    /// Histograms of the paper's metrics ([`QualityOptions::histogram_bins`] bins).
    pub histograms: Histograms,
}

/// A quad refers to a point that does not exist.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("quad {quad} refers to point {point}, but there are only {points} points")]
pub struct QualityError {
    /// Index of the offending quad.
    pub quad: usize,
    /// The out-of-range point index.
    pub point: u32,
    /// Number of points.
    pub points: usize,
}

// ---------------------------------------------------------------------------
// Per-quad metrics
// ---------------------------------------------------------------------------

/// Verdict-style clamp of a metric into `[-METRIC_MAX, METRIC_MAX]`.
fn clamp_metric(v: f64) -> f64 {
    if v > 0.0 {
        v.min(METRIC_MAX)
    } else {
        v.max(-METRIC_MAX)
    }
}

/// Principal axes computed from the nodes as Verdict does: `X1 = P1+P2−P0−P3`,
/// `X2 = P2+P3−P0−P1`.
fn principal_axes(p: &[DVec2; 4]) -> [DVec2; 2] {
    [p[1] + p[2] - p[0] - p[3], p[2] + p[3] - p[0] - p[1]]
}

/// The zero threshold of the Verdict bundled with VTK 9.7 (`VERDICT_DBL_MIN`
/// there): `2.220446049250313e-15`, ten times the machine epsilon.  The older
/// standalone Verdict used `1e-30`; the fixture `tests/data/vtk_quad_quality.json`
/// shows VTK 9.7's thresholds are these (see [`verdict`]).
pub const VTK_DBL_MIN: f64 = 2.220446049250313e-15;

/// Verdict's `normalize`: the unit vector and the length, or the zero vector
/// and 0 if the length is not above `2 · VTK_DBL_MIN`.
fn vnormalize(v: DVec2) -> (DVec2, f64) {
    let mag = v.length();
    if mag > VTK_DBL_MIN * 2.0 {
        (v / mag, mag)
    } else {
        (DVec2::ZERO, 0.0)
    }
}

/// Verdict's element scaling: the centroid of the corners and the diagonal of
/// their bounding box (centre 0 and size 1 if the diagonal is below `VTK_DBL_MIN`).
fn elem_scaling(p: &[DVec2]) -> (DVec2, f64) {
    let mut lo = DVec2::splat(METRIC_MAX);
    let mut hi = DVec2::splat(-METRIC_MAX);
    let mut c = DVec2::ZERO;
    for q in p {
        lo = lo.min(*q);
        hi = hi.max(*q);
        c += *q;
    }
    c /= p.len() as f64;
    let len = (hi - lo).length();
    if len < VTK_DBL_MIN {
        (DVec2::ZERO, 1.0)
    } else {
        (c, len)
    }
}

/// Verdict's `signed_corner_areas` (on the unscaled corners): the corner cross
/// products measured along the quad's unit centre normal `X1 × X2` (computed
/// from the edges), so a clockwise quad has positive areas too.  All zero if
/// `|X1 × X2| ≤ 2 · VTK_DBL_MIN` (an absolute threshold, as in VTK).
fn verdict_corner_areas(e: &[DVec2; 4]) -> [f64; 4] {
    let c = corner_areas_of(e);
    let n = (e[0] - e[2]).perp_dot(e[1] - e[3]);
    // The centre normal is (0, 0, n); normalising it gives ±1, or 0 below threshold.
    let s = if n.abs() > VTK_DBL_MIN * 2.0 {
        n / n.abs()
    } else {
        0.0
    };
    [s * c[0], s * c[1], s * c[2], s * c[3]]
}

/// Verdict's test for a quad collapsed to a triangle: `P3 == P2` exactly.
fn is_collapsed(p: &[DVec2; 4]) -> bool {
    p[3] == p[2]
}

/// Verdict `tri_scaled_jacobian` of `(P0, P1, P2)` (used for collapsed quads).
fn tri_scaled_jacobian(p: &[DVec2; 4]) -> f64 {
    let (_, size) = elem_scaling(&p[..3]);
    let e0 = (p[1] - p[0]) / size;
    let e1 = (p[2] - p[0]) / size;
    let e2 = (p[2] - p[1]) / size;
    let first = e1 - e0;
    let second = e2 - e0;
    let jac = first.perp_dot(second).abs();
    let (l0, l1, l2) = (e0.length(), e1.length(), e2.length());
    let max_prod = (l0 * l1).max((l1 * l2).max(l0 * l2));
    if max_prod < VTK_DBL_MIN {
        return 0.0;
    }
    clamp_metric(jac * (2.0 / 3.0f64.sqrt()) / max_prod)
}

/// Verdict `tri_condition` of `(P0, P1, P2)` (used for collapsed quads).
fn tri_condition(p: &[DVec2; 4]) -> f64 {
    let (_, size) = elem_scaling(&p[..3]);
    let v1 = (p[1] - p[0]) / size;
    let v2 = (p[2] - p[0]) / size;
    let areax2 = v1.perp_dot(v2).abs();
    if areax2 == 0.0 {
        return METRIC_MAX;
    }
    let c = (v1.dot(v1) + v2.dot(v2) - v1.dot(v2)) / (areax2 * 3.0f64.sqrt());
    c.min(METRIC_MAX)
}

/// Verdict/VTK quad metrics, each a function of the four corners
/// (counter-clockwise or clockwise; Verdict does not depend on orientation).
///
/// These follow the Verdict bundled with VTK 9.7 (checked against VTK 9.7.2
/// by `tests/data/vtk_quad_quality.json`): each quad is first scaled by the
/// diagonal of its bounding box (so the thresholds below are relative to the
/// quad's size), lengths and areas below [`VTK_DBL_MIN`] count as zero, and
/// [`METRIC_MAX`] stands for "infinite".  One threshold is absolute: the
/// centre normal `X1 × X2` of the *unscaled* quad must exceed
/// `2 · VTK_DBL_MIN` (≈ 4.4e-15, e.g. a square larger than 3.3e-8 units), or
/// VTK reports scaled Jacobian 0 and condition [`METRIC_MAX`].
pub mod verdict {
    use super::*;

    /// What the four metrics share, computed once per quad: the element
    /// scaling, the corners scaled by it, the edges and the centre-normal
    /// signed corner areas over the size squared. Each metric does the same
    /// arithmetic on these as it would on its own, so the bits are those of
    /// computing them one by one.
    pub(super) struct Shared {
        p: [DVec2; 4],
        scaled: [DVec2; 4],
        /// The edges `P_{k+1} − P_k` over the size. The condition's
        /// `(P_k − P_{k+1}) / size` is `−es[k]` and its
        /// `(P_k − P_{k−1}) / size` is `es[k − 1]`, to the bit (a
        /// difference negates exactly, and so does a quotient), so it
        /// reads these instead of dividing sixteen times again.
        es: [DVec2; 4],
        areas: [f64; 4],
    }

    impl Shared {
        pub(super) fn new(p: [DVec2; 4]) -> Self {
            let (c, size) = elem_scaling(&p);
            let scaled = [
                (p[0] - c) / size,
                (p[1] - c) / size,
                (p[2] - c) / size,
                (p[3] - c) / size,
            ];
            let e = edge_vectors(&p);
            let mut areas = verdict_corner_areas(&e);
            for ak in &mut areas {
                *ak /= size * size;
            }
            let es = [e[0] / size, e[1] / size, e[2] / size, e[3] / size];
            Shared {
                p,
                scaled,
                es,
                areas,
            }
        }
    }

    /// The four metrics of one quad: max edge ratio, skew, scaled Jacobian,
    /// condition.
    pub(super) fn all(p: [DVec2; 4]) -> [f64; 4] {
        let s = Shared::new(p);
        [
            max_edge_ratio_of(&s),
            skew_of(&s),
            scaled_jacobian_of(&s),
            condition_of(&s),
        ]
    }

    /// `quad_max_edge_ratio`: `max(|X1|/|X2|, |X2|/|X1|)`; [`METRIC_MAX`] if an
    /// axis is shorter than [`VTK_DBL_MIN`] (relative to the quad's size).
    pub fn max_edge_ratio(p: [DVec2; 4]) -> f64 {
        max_edge_ratio_of(&Shared::new(p))
    }

    fn max_edge_ratio_of(s: &Shared) -> f64 {
        let [a1, a2] = principal_axes(&s.scaled);
        let (l1, l2) = (a1.length(), a2.length());
        if l1 < VTK_DBL_MIN || l2 < VTK_DBL_MIN {
            return METRIC_MAX;
        }
        clamp_metric((l1 / l2).max(l2 / l1))
    }

    /// `quad_skew`: `|X̂1 · X̂2|`; 0 if an axis (relative to the quad's size)
    /// is not longer than `2 · VTK_DBL_MIN`.
    pub fn skew(p: [DVec2; 4]) -> f64 {
        skew_of(&Shared::new(p))
    }

    fn skew_of(s: &Shared) -> f64 {
        let [a1, a2] = principal_axes(&s.scaled);
        let (u1, l1) = vnormalize(a1);
        if l1 < VTK_DBL_MIN {
            return 0.0;
        }
        let (u2, l2) = vnormalize(a2);
        if l2 < VTK_DBL_MIN {
            return 0.0;
        }
        u1.dot(u2).abs().min(METRIC_MAX)
    }

    /// `quad_scaled_jacobian`: minimum over corners of the (centre-normal
    /// signed) corner area over the product of its two edge lengths; 0 if an
    /// edge is shorter than [`VTK_DBL_MIN`] relative to the quad's size; the
    /// triangle formula if `P3 == P2`.
    pub fn scaled_jacobian(p: [DVec2; 4]) -> f64 {
        scaled_jacobian_of(&Shared::new(p))
    }

    fn scaled_jacobian_of(s: &Shared) -> f64 {
        if is_collapsed(&s.p) {
            return tri_scaled_jacobian(&s.p);
        }
        let (es, a) = (&s.es, &s.areas);
        let l = [
            es[0].length(),
            es[1].length(),
            es[2].length(),
            es[3].length(),
        ];
        if l.iter().any(|&x| x < VTK_DBL_MIN) {
            return 0.0;
        }
        let mut m = METRIC_MAX;
        for k in 0..4 {
            m = m.min(a[k] / (l[k] * l[(k + 3) % 4]));
        }
        clamp_metric(m)
    }

    /// `quad_condition`: maximum over corners of `(|a|² + |b|²) / (2 · area)`;
    /// [`METRIC_MAX`] if a corner area is below [`VTK_DBL_MIN`] relative to the
    /// quad's size squared; the triangle formula if `P3 == P2`.
    pub fn condition(p: [DVec2; 4]) -> f64 {
        condition_of(&Shared::new(p))
    }

    fn condition_of(s: &Shared) -> f64 {
        if is_collapsed(&s.p) {
            return tri_condition(&s.p);
        }
        let (es, a) = (&s.es, &s.areas);
        let mut m: f64 = 0.0;
        for k in 0..4 {
            // xxi = (P_k − P_{k+1}) / size = −es[k], whose square is es[k]'s;
            // xet = (P_k − P_{k−1}) / size = es[k − 1].
            let (xxi, xet) = (es[k], es[(k + 3) % 4]);
            let c = if a[k] < VTK_DBL_MIN {
                METRIC_MAX
            } else {
                (xxi.dot(xxi) + xet.dot(xet)) / a[k]
            };
            m = m.max(c);
        }
        if m >= METRIC_MAX {
            METRIC_MAX
        } else if m <= -METRIC_MAX {
            -METRIC_MAX
        } else {
            m / 2.0
        }
    }
}

/// Sines of the four corner angles (the paper's scaled Jacobian per corner),
/// signed with the given orientation: `(a × b) / (|a||b|)` at corner `k`, with
/// `a = P_{k+1} − P_k`, `b = P_{k−1} − P_k`.  A corner with an edge shorter
/// than [`METRIC_MIN`] gives 0.
pub fn corner_sines(p: [DVec2; 4]) -> [f64; 4] {
    let e = edge_vectors(&p);
    let c = corner_areas_of(&e);
    let l = [e[0].length(), e[1].length(), e[2].length(), e[3].length()];
    let mut s = [0.0; 4];
    for k in 0..4 {
        let (la, lb) = (l[k], l[(k + 3) % 4]);
        s[k] = if la < METRIC_MIN || lb < METRIC_MIN {
            0.0
        } else {
            c[k] / (la * lb)
        };
    }
    s
}

/// All metrics of one quad (corners counter-clockwise).
pub fn quad_quality(p: [DVec2; 4]) -> QuadQuality {
    quality_and_sines(p).0
}

/// [`quad_quality`] and the corner sines it was made from, which the
/// per-vertex scaled Jacobian takes its minima of.
#[inline]
fn quality_and_sines(p: [DVec2; 4]) -> (QuadQuality, [f64; 4]) {
    let [a1, a2] = principal_axes(&p);
    let (l1, l2) = (a1.length(), a2.length());
    let (aspect_ratio, skew_angle) = if l1 < METRIC_MIN || l2 < METRIC_MIN {
        (0.0, 90.0)
    } else {
        let cos = ((a1 / l1).dot(a2 / l2)).clamp(-1.0, 1.0);
        (l1.min(l2) / l1.max(l2), cos.acos().to_degrees())
    };
    let s = corner_sines(p);
    let scaled_jacobian = s[0].min(s[1]).min(s[2]).min(s[3]);
    // The largest over the corners of the Frobenius condition number of
    // [â b̂] over its ideal 2, (1+1)/(2 sin θ), which is 1/sin θ to the bit
    // (doubling is exact, so both quotients round the same real). A
    // rounded 1/x only falls as x grows, so the largest is that of the
    // smallest sine, the scaled Jacobian: one division, not four. (A NaN
    // sine drops out of both the minimum and the maximum.)
    let condition_number = if scaled_jacobian < METRIC_MIN {
        METRIC_MAX
    } else {
        (1.0 / scaled_jacobian).max(1.0)
    };
    let [max_edge_ratio, skew, verdict_scaled_jacobian, verdict_condition] = verdict::all(p);
    let quality = QuadQuality {
        aspect_ratio,
        skew_angle,
        scaled_jacobian,
        condition_number: condition_number.min(METRIC_MAX),
        max_edge_ratio,
        skew,
        verdict_scaled_jacobian,
        verdict_condition,
    };
    (quality, s)
}

// ---------------------------------------------------------------------------
// Per-vertex scaled Jacobian (paper Eq. 2)
// ---------------------------------------------------------------------------

/// The paper's per-vertex scaled Jacobian (Eq. 2).
///
/// For vertex `i` with edge-connected neighbours `x_j` ordered around it, the
/// paper takes `det[ê_j ê_{j+1}]` of consecutive normalised edge vectors
/// `e_j = x_j − x_i` and keeps the minimum.  In a conforming quad mesh two
/// consecutive edges around a vertex bound exactly one incident quad, and
/// that pair is the quad's corner at the vertex; so the vertex value is the
/// minimum of [`corner_sines`] over the corners of the incident quads.  At a
/// boundary vertex the pair spanning the outside of the domain bounds no quad
/// and is not counted.  This is implemented through the incident quads.
///
/// Returns one value per point; a point used by no quad gets `NaN`.
/// Quads referring to a point out of range are skipped.
pub fn vertex_scaled_jacobian(points: &[DVec2], quads: &[[u32; 4]]) -> Vec<f64> {
    let minima = VertexMinima::new(points.len());
    quads.par_iter().for_each(|q| {
        if let Some(p) = gather(points, q) {
            minima.add(q, corner_sines(p));
        }
    });
    minima.into_values()
}

/// Each point's smallest corner sine so far. A minimum is exact whatever
/// the order, so quads can add theirs in parallel: each slot holds an
/// order-preserving integer key (u64::MAX: no quad yet).
struct VertexMinima(Vec<std::sync::atomic::AtomicU64>);

impl VertexMinima {
    fn new(points: usize) -> Self {
        VertexMinima(
            (0..points)
                .into_par_iter()
                .map(|_| std::sync::atomic::AtomicU64::new(u64::MAX))
                .collect(),
        )
    }

    /// Corner k of quad `q` has sine `s[k]` (NaN passed over).
    ///
    /// x86 has no atomic minimum: `fetch_min` is a locked compare-exchange
    /// loop, four per quad. A plain load first skips it where the key
    /// could not lower the minimum (keys only fall, so such a `fetch_min`
    /// would change nothing). Of a point's four corners met in no
    /// particular order, about two lower its minimum (2.08 expected).
    #[inline]
    fn add(&self, q: &[u32; 4], s: [f64; 4]) {
        use std::sync::atomic::Ordering::Relaxed;
        for k in 0..4 {
            if !s[k].is_nan() {
                let (slot, key) = (&self.0[q[k] as usize], order_key(s[k]));
                if key < slot.load(Relaxed) {
                    slot.fetch_min(key, Relaxed);
                }
            }
        }
    }

    /// The minima, NaN where no quad added one.
    fn into_values(self) -> Vec<f64> {
        self.0
            .into_par_iter()
            .map(|a| match a.into_inner() {
                u64::MAX => f64::NAN,
                key => from_order_key(key),
            })
            .collect()
    }
}

/// An integer that orders as the (non-NaN) float does: negative floats have
/// all bits flipped, the others only their sign bit.
fn order_key(x: f64) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 1 {
        !b
    } else {
        b | (1 << 63)
    }
}

fn from_order_key(k: u64) -> f64 {
    f64::from_bits(if k >> 63 == 1 { k & !(1 << 63) } else { !k })
}

fn gather(points: &[DVec2], q: &[u32; 4]) -> Option<[DVec2; 4]> {
    Some([
        *points.get(q[0] as usize)?,
        *points.get(q[1] as usize)?,
        *points.get(q[2] as usize)?,
        *points.get(q[3] as usize)?,
    ])
}

// ---------------------------------------------------------------------------
// Deterministic statistics
// ---------------------------------------------------------------------------

/// Statistics of `n` values produced by `f(0..n)`, with the chunked,
/// thread-count-independent reduction described in the module docs.
fn stats_with<F>(n: usize, f: F) -> Stats
where
    F: Fn(usize) -> f64 + Sync,
{
    let chunks = n.div_ceil(REDUCTION_CHUNK);
    let range = |c: usize| (c * REDUCTION_CHUNK)..((c + 1) * REDUCTION_CHUNK).min(n);
    let partial: Vec<(f64, f64, f64)> = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let (mut sum, mut lo, mut hi) = (0.0, f64::INFINITY, f64::NEG_INFINITY);
            for i in range(c) {
                let x = f(i);
                sum += x;
                lo = lo.min(x);
                hi = hi.max(x);
            }
            (sum, lo, hi)
        })
        .collect();
    let (mut sum, mut min, mut max) = (0.0, f64::INFINITY, f64::NEG_INFINITY);
    for (s, lo, hi) in partial {
        sum += s;
        min = min.min(lo);
        max = max.max(hi);
    }
    let avg = sum / n as f64;
    let partial_sq: Vec<f64> = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut ss = 0.0;
            for i in range(c) {
                let d = f(i) - avg;
                ss += d * d;
            }
            ss
        })
        .collect();
    let ss: f64 = partial_sq.into_iter().fold(0.0, |a, b| a + b);
    summary::finish(n, min, max, avg, ss)
}

/// Statistics of a slice of values (deterministic; empty → all zeros;
/// NaN values poison `avg`/`std` but are ignored by `min`/`max`).
pub fn stats_of(values: &[f64]) -> Stats {
    stats_with(values.len(), |i| values[i])
}

/// Statistics of one metric over all cells.
pub fn metric_stats(per_cell: &PerCell, metric: Metric) -> Stats {
    stats_of(per_cell.column(metric))
}

/// Statistics of one metric over a subset of cells given by index
/// (e.g. the boundary-layer cells).  Indices out of range are ignored.
pub fn stats_of_subset(per_cell: &PerCell, indices: &[u32], metric: Metric) -> Stats {
    let values = per_cell.column(metric);
    let n = values.len();
    if indices.iter().all(|&i| (i as usize) < n) {
        stats_with(indices.len(), |k| values[indices[k] as usize])
    } else {
        let valid: Vec<u32> = indices
            .iter()
            .copied()
            .filter(|&i| (i as usize) < n)
            .collect();
        stats_with(valid.len(), |k| values[valid[k] as usize])
    }
}

/// Paper-metric statistics over all cells (`None`) or over a subset of cell indices.
pub fn paper_stats(per_cell: &PerCell, subset: Option<&[u32]>) -> PaperStats {
    let st = |m| match subset {
        None => metric_stats(per_cell, m),
        Some(ix) => stats_of_subset(per_cell, ix, m),
    };
    PaperStats {
        aspect_ratio: st(Metric::AspectRatio),
        skew_angle: st(Metric::SkewAngle),
        scaled_jacobian: st(Metric::ScaledJacobian),
        condition_number: st(Metric::ConditionNumber),
    }
}

/// Verdict-metric statistics over all cells (`None`) or over a subset of cell indices.
pub fn verdict_stats(per_cell: &PerCell, subset: Option<&[u32]>) -> VerdictStats {
    let st = |m| match subset {
        None => metric_stats(per_cell, m),
        Some(ix) => stats_of_subset(per_cell, ix, m),
    };
    VerdictStats {
        max_edge_ratio: st(Metric::MaxEdgeRatio),
        skew: st(Metric::Skew),
        scaled_jacobian: st(Metric::VerdictScaledJacobian),
        condition: st(Metric::VerdictCondition),
    }
}

/// Fraction (in `[0, 1]`) of the cells — all of them (`None`) or the given
/// subset — whose paper skew angle lies within `90° ± deg` (inclusive).
/// Indices out of range are ignored; an empty set gives 0.
pub fn skew_within(per_cell: &PerCell, subset: Option<&[u32]>, deg: f64) -> f64 {
    let skew = per_cell.column(Metric::SkewAngle);
    let hit = |angle: f64| (angle - 90.0).abs() <= deg;
    let (n, k) = match subset {
        None => (skew.len(), skew.par_iter().filter(|&&a| hit(a)).count()),
        Some(ix) => {
            let mut n = 0usize;
            let mut k = 0usize;
            for &i in ix {
                if let Some(&angle) = skew.get(i as usize) {
                    n += 1;
                    k += usize::from(hit(angle));
                }
            }
            (n, k)
        }
    };
    if n == 0 {
        0.0
    } else {
        k as f64 / n as f64
    }
}

/// Histogram of `values` with `bins` equal bins over `[min, max]` of the
/// finite values (a degenerate range `[v, v]` is widened to `[v − 0.5, v + 0.5]`).
/// NaN and infinite values are not counted.  `bins == 0` or no finite value
/// gives an empty histogram.
pub fn histogram(values: &[f64], bins: usize) -> Histogram {
    histogram_with(values.len(), |i| values[i], bins)
}

/// `bins` equal bins over [lo, hi]: their `bins + 1` edges, the last exactly hi.
fn bin_edges(lo: f64, hi: f64, bins: usize) -> Vec<f64> {
    let width = hi - lo;
    (0..=bins)
        .map(|i| {
            if i == bins {
                hi
            } else {
                lo + width * (i as f64 / bins as f64)
            }
        })
        .collect()
}

fn histogram_with<F>(n: usize, f: F, bins: usize) -> Histogram
where
    F: Fn(usize) -> f64 + Sync,
{
    let empty = Histogram {
        edges: Vec::new(),
        counts: Vec::new(),
    };
    if bins == 0 || n == 0 {
        return empty;
    }
    let chunks = n.div_ceil(REDUCTION_CHUNK);
    let range = |c: usize| (c * REDUCTION_CHUNK)..((c + 1) * REDUCTION_CHUNK).min(n);
    let (lo, hi) = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for i in range(c) {
                let x = f(i);
                if x.is_finite() {
                    lo = lo.min(x);
                    hi = hi.max(x);
                }
            }
            (lo, hi)
        })
        .collect::<Vec<_>>()
        .into_iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (c, d)| {
            (a.min(c), b.max(d))
        });
    if lo > hi {
        return empty;
    }
    let (lo, hi) = if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, hi + 0.5)
    };
    let width = hi - lo;
    let edges = bin_edges(lo, hi, bins);
    let counts = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut counts = vec![0u64; bins];
            for i in range(c) {
                let x = f(i);
                if !x.is_finite() {
                    continue;
                }
                counts[summary::bin_of(x, lo, width, bins)] += 1;
            }
            counts
        })
        .reduce(
            || vec![0u64; bins],
            |mut a, b| {
                for (x, y) in a.iter_mut().zip(b) {
                    *x += y;
                }
                a
            },
        );
    Histogram { edges, counts }
}

// ---------------------------------------------------------------------------
// Whole mesh
// ---------------------------------------------------------------------------

/// Quality of a mesh with the default options.
///
/// # Panics
/// If a quad refers to a point index out of range (a broken mesh; use
/// [`try_mesh_quality`] to get an error instead).
pub fn mesh_quality(points: &[DVec2], quads: &[[u32; 4]]) -> QualityReport {
    mesh_quality_with(points, quads, &QualityOptions::default())
}

/// Quality of a mesh.
///
/// # Panics
/// If a quad refers to a point index out of range (use [`try_mesh_quality`]).
pub fn mesh_quality_with(
    points: &[DVec2],
    quads: &[[u32; 4]],
    opts: &QualityOptions,
) -> QualityReport {
    match try_mesh_quality(points, quads, opts) {
        Ok(r) => r,
        Err(e) => panic!("mesh_quality: {e}"),
    }
}

/// Quality of a mesh; an error if a quad refers to a point out of range.
pub fn try_mesh_quality(
    points: &[DVec2],
    quads: &[[u32; 4]],
    opts: &QualityOptions,
) -> Result<QualityReport, QualityError> {
    let out_of_range = |v: &u32| *v as usize >= points.len();
    let first_bad = crate::mesh::first_where(quads.len(), |i| quads[i].iter().any(out_of_range));
    if let Some((quad, &point)) =
        first_bad.and_then(|i| quads[i].iter().find(|v| out_of_range(v)).map(|v| (i, v)))
    {
        return Err(QualityError {
            quad,
            point,
            points: points.len(),
        });
    }
    // The per-vertex minima take the corner sines of the same pass.
    let minima = VertexMinima::new(points.len());
    let (per_cell, first_pass) = PerCell::compute_summed(quads.len(), |i| {
        let q = &quads[i];
        let (quality, sines) = quality_and_sines([
            points[q[0] as usize],
            points[q[1] as usize],
            points[q[2] as usize],
            points[q[3] as usize],
        ]);
        minima.add(q, sines);
        quality
    });
    let vsj = minima.into_values();
    // By fixed chunks, each folded in order, then the chunks in order: a
    // minimum whatever the grouping, and with fixed groups even the sign
    // of a zero minimum (the one thing the grouping could choose) does not
    // depend on the thread count.
    let vertex_scaled_jacobian_min = vsj
        .par_chunks(REDUCTION_CHUNK)
        .map(|c| {
            c.iter()
                .copied()
                .filter(|x| !x.is_nan())
                .fold(f64::INFINITY, f64::min)
        })
        .collect::<Vec<f64>>()
        .into_iter()
        .fold(f64::INFINITY, f64::min);
    let vertex_scaled_jacobian_min = if vertex_scaled_jacobian_min.is_finite() {
        vertex_scaled_jacobian_min
    } else {
        0.0
    };
    let summary::Summary { stats, histograms } =
        summary::summarize_with(&per_cell, &first_pass, opts.histogram_bins);
    let [aspect_ratio, skew_angle, scaled_jacobian, condition_number] = histograms;
    let histograms = Histograms {
        aspect_ratio,
        skew_angle,
        scaled_jacobian,
        condition_number,
    };
    let [s_ar, s_skew, s_sj, s_cn, s_mer, s_vskew, s_vsj, s_vcond] = stats;
    let inverted_cells = per_cell
        .column(Metric::ScaledJacobian)
        .par_iter()
        .filter(|&&sj| sj < 0.0)
        .count();
    Ok(QualityReport {
        cells: per_cell.len(),
        inverted_cells,
        paper: PaperStats {
            aspect_ratio: s_ar,
            skew_angle: s_skew,
            scaled_jacobian: s_sj,
            condition_number: s_cn,
        },
        verdict: VerdictStats {
            max_edge_ratio: s_mer,
            skew: s_vskew,
            scaled_jacobian: s_vsj,
            condition: s_vcond,
        },
        vertex_scaled_jacobian_min,
        histograms,
        vertex_scaled_jacobian: vsj,
        per_cell,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The paper's condition number from the smallest sine is the
        /// largest of the four corners' (1+1)/(2 sin θ), bit for bit, on
        /// any quad: convex, folded, flat or with a corner on another.
        #[test]
        fn the_condition_from_the_smallest_sine_is_the_corners_largest(
            c in proptest::array::uniform8(prop_oneof![-3.0f64..3.0, Just(0.0), Just(1.0)]),
        ) {
            let p = [
                DVec2::new(c[0], c[1]),
                DVec2::new(c[2], c[3]),
                DVec2::new(c[4], c[5]),
                DVec2::new(c[6], c[7]),
            ];
            let per_corner = corner_sines(p).iter().fold(1.0f64, |m, &sk| {
                m.max(if sk < METRIC_MIN { METRIC_MAX } else { (1.0 + 1.0) / (2.0 * sk) })
            });
            let got = quad_quality(p).condition_number;
            prop_assert_eq!(got.to_bits(), per_corner.min(METRIC_MAX).to_bits());
        }
    }
}
