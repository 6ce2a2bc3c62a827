//! What the solvers' own mesh checks will say of the written mesh: OpenFOAM's
//! `checkMesh` (face non-orthogonality, face skewness and cell aspect
//! ratio, with its limits)
//! and Fluent's orthogonal quality, from the face list the writers read.
//!
//! The shape metrics of stage 6 judge each quad alone; a finite-volume
//! solver's errors come from pairs of cells: the line between two cell
//! centres should cross their face at its centre (skewness) and along its
//! normal (non-orthogonality). A mesh can have every scaled Jacobian above
//! 0.5 and still fail `checkMesh`, so the run reports these beside the
//! quality and warns where a solver's check will fail.
//!
//! The definitions are OpenFOAM's `primitiveMeshTools` and Fluent's manual,
//! reduced to a 2D mesh extruded one cell thick (the polyMesh archmesh
//! writes): every cell centre is its quad's area centroid (the prism's
//! volume centroid), every side face centre its edge's midpoint, and the
//! front and back faces have no skewness (their centres lie straight above
//! and below the cell's). The nightly validation compares these figures
//! with `checkMesh`'s own on every mesh it judges.

use archmesh_writers::facemesh::{Face, FaceMesh};
use glam::DVec2;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

/// `checkMesh`'s SMALL: a face whose orthogonality (cosine) is at or below
/// it is an error ("non-orthogonality errors", a failed check), one above
/// it but below cos 70° only severe.
pub const ORTHOGONALITY_ERROR_COSINE: f64 = 1e-15;
/// `checkMesh` warns ("severely non-orthogonal") above this angle, degrees;
/// it fails a face only at 90° or more.
pub const SEVERE_NON_ORTHOGONALITY_DEG: f64 = 70.0;
/// `checkMesh` fails a mesh with a face skewness above this.
pub const MAX_SKEWNESS: f64 = 4.0;
/// `checkMesh` fails a mesh with a cell aspect ratio above this.
pub const MAX_ASPECT_RATIO: f64 = 1000.0;
/// Fluent's manual: the minimum orthogonal quality should stay above this
/// (0 is worst, 1 best).
pub const MIN_ORTHOGONAL_QUALITY: f64 = 0.01;

/// Figures of [`solver_checks`], as `report.json`'s `solver_checks`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SolverChecks {
    pub openfoam: FoamChecks,
    pub fluent: FluentChecks,
}

/// What `checkMesh` prints for the polyMesh.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FoamChecks {
    /// "Mesh non-orthogonality Max", degrees, over the internal faces (0
    /// with none).
    pub non_orthogonality_max_deg: f64,
    /// "… average", degrees: as `checkMesh` takes it, the angle whose
    /// cosine is the mean cosine of the internal faces (close to their
    /// root-mean-square angle, not their mean angle).
    pub non_orthogonality_avg_deg: f64,
    /// Internal faces above [`SEVERE_NON_ORTHOGONALITY_DEG`] but not
    /// errors (a warning).
    pub severely_non_orthogonal_faces: usize,
    /// Internal faces whose cosine is at or below
    /// [`ORTHOGONALITY_ERROR_COSINE`], about 90° or more (a failed check).
    pub non_orthogonality_errors: usize,
    /// Where the most non-orthogonal face's centre lies, metres.
    pub non_orthogonality_max_at: [f64; 2],
    /// "Max skewness", over every face (internal and boundary).
    pub skewness_max: f64,
    /// Faces above [`MAX_SKEWNESS`] ("highly skew faces", a failed check).
    pub highly_skew_faces: usize,
    /// Where the most skew face's centre lies, metres.
    pub skewness_max_at: [f64; 2],
    /// "Max aspect ratio": of a 2D mesh, per cell the larger over the
    /// smaller of its faces' summed x and y area components (so a thin
    /// cell along a diagonal wall counts as square).
    pub aspect_ratio_max: f64,
    /// Cells above [`MAX_ASPECT_RATIO`] (a failed check).
    pub high_aspect_ratio_cells: usize,
    /// The cell of largest aspect ratio's centre, metres.
    pub aspect_ratio_max_at: [f64; 2],
}

/// Fluent's orthogonal quality of the cells (1 best, 0 worst). Kept as
/// computed, not clamped: a cosine below 0 (a face beyond 90°) shows as a
/// negative quality.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FluentChecks {
    pub orthogonal_quality_min: f64,
    pub orthogonal_quality_avg: f64,
    /// Cells below [`MIN_ORTHOGONAL_QUALITY`].
    pub cells_below_limit: usize,
    /// The worst cell's centre, metres.
    pub orthogonal_quality_min_at: [f64; 2],
}

/// One face's figures.
#[derive(Clone, Copy)]
struct FaceFigures {
    /// cos of the angle between the centres' line and the face normal
    /// (internal faces).
    orthogonality: Option<f64>,
    skewness: f64,
    /// The smallest cosine of Fluent's orthogonal quality the face gives
    /// its owner, and its neighbour (internal faces).
    owner_cosine: f64,
    neighbour_cosine: f64,
    centre: DVec2,
}

/// Faces (and cells) per partial result: the partials are combined in
/// order, so sums do not depend on how the runs fall to threads.
const RUN: usize = 4096;

/// The checks' figures cell by cell, in the writers' cell order (that of
/// `mesh.vtu` and of the polyMesh), as `checkMesh -writeFields` gives the
/// first two: what a user colours the mesh by to find the cells behind a
/// warning.
#[derive(Debug, Clone, PartialEq)]
pub struct CellFigures {
    /// The largest non-orthogonality of the cell's internal faces, degrees
    /// (0 for a cell with none: `checkMesh` counts a boundary face as
    /// orthogonal).
    pub non_orthogonality_deg: Vec<f64>,
    /// The largest skewness of the cell's faces, internal and boundary.
    pub skewness: Vec<f64>,
    /// `checkMesh`'s aspect ratio of the cell.
    pub aspect_ratio: Vec<f64>,
    /// Fluent's orthogonal quality of the cell.
    pub orthogonal_quality: Vec<f64>,
}

impl CellFigures {
    /// The arrays' names in `mesh.vtu`, in the order of [`CellFigures::columns`].
    pub const NAMES: [&'static str; 4] = [
        "checkmesh_non_orthogonality",
        "checkmesh_skewness",
        "checkmesh_aspect_ratio",
        "fluent_orthogonal_quality",
    ];

    /// The four arrays, in the order of [`CellFigures::NAMES`].
    pub fn columns(&self) -> [&[f64]; 4] {
        [
            &self.non_orthogonality_deg,
            &self.skewness,
            &self.aspect_ratio,
            &self.orthogonal_quality,
        ]
    }
}

/// The solvers' checks of `faces` (see [`checks_and_cell_figures`]).
pub fn solver_checks(faces: &FaceMesh<'_>) -> SolverChecks {
    checks_and_cell_figures(faces).0
}

/// The solvers' checks of `faces`, and their figures cell by cell. Every
/// figure is the same whatever the thread count: maxima and minima are
/// exact (the per-cell ones are atomic minima of order keys), and the
/// sums are taken over fixed runs of faces and cells, added in order.
/// Beside the face list it holds the cells' centres and four figures (48
/// bytes per cell), no per-face array; it hands back 32 bytes per cell.
pub fn checks_and_cell_figures(faces: &FaceMesh<'_>) -> (SolverChecks, CellFigures) {
    let point = |i: u32| DVec2::from(faces.point(i));
    let (centres, aspect_ratios, aspect_ratio, high_aspect_ratio_cells) =
        centres_and_aspect_ratios(faces);
    let keys_at = |x: f64| -> Vec<AtomicU64> {
        (0..centres.len())
            .map(|_| AtomicU64::new(order_key(x)))
            .collect()
    };
    // The least cosine of each cell: of Fluent's quality, and of its
    // internal faces' orthogonality (a boundary face's is 1, as in
    // checkMesh's field); and the largest skewness.
    let (quality, orthogonality, skew) = (keys_at(f64::INFINITY), keys_at(1.0), keys_at(0.0));
    let partials: Vec<FacePartial> = faces
        .faces()
        .par_chunks(RUN)
        .enumerate()
        .map(|(k, run)| {
            let mut partial = FacePartial::default();
            for (i, f) in run.iter().enumerate() {
                let ends = [point(f.nodes[0]), point(f.nodes[1])];
                let fig = face_figures(f, ends, &centres);
                let own = f.owner as usize;
                lower(&quality[own], fig.owner_cosine);
                raise(&skew[own], fig.skewness);
                if let (Some(n), Some(c)) = (f.neighbour_cell(), fig.orthogonality) {
                    let n = n as usize;
                    lower(&quality[n], fig.neighbour_cosine);
                    raise(&skew[n], fig.skewness);
                    lower(&orthogonality[own], c);
                    lower(&orthogonality[n], c);
                }
                partial.add(k * RUN + i, &fig);
            }
            partial
        })
        .collect();
    let total = partials
        .into_iter()
        .fold(FacePartial::default(), FacePartial::then);
    // In the keys' own allocation (maps between types of one size collect
    // in place), the arithmetic (an arc cosine a cell) in parallel.
    let read = |keys: Vec<AtomicU64>, f: fn(f64) -> f64| -> Vec<f64> {
        let mut bits: Vec<u64> = keys.into_iter().map(AtomicU64::into_inner).collect();
        bits.par_iter_mut()
            .for_each(|k| *k = f(from_order_key(*k)).to_bits());
        bits.into_iter().map(f64::from_bits).collect()
    };
    let quality = read(quality, |q| q);
    let checks = SolverChecks {
        openfoam: FoamChecks {
            aspect_ratio_max: if centres.is_empty() {
                0.0
            } else {
                aspect_ratio.value
            },
            high_aspect_ratio_cells,
            aspect_ratio_max_at: aspect_ratio.at.to_array(),
            ..total.foam_checks()
        },
        fluent: fluent_checks(&quality, &centres),
    };
    drop(centres);
    let figures = CellFigures {
        // Not `min`, which would hide a NaN.
        non_orthogonality_deg: read(orthogonality, |c| {
            if c > 1.0 { 1.0 } else { c }.acos().to_degrees()
        }),
        skewness: read(skew, |s| s),
        aspect_ratio: aspect_ratios,
        orthogonal_quality: quality,
    };
    (checks, figures)
}

/// The area centroid of a quad (counter-clockwise corners), its mean
/// corner if it has no area. Taken about the mean corner: the shoelace sum
/// of absolute coordinates cancels catastrophically for a thin cell far
/// from the origin (a 0.1 mm layer cell 300 m out lost 7 digits of its
/// area that way).
pub fn area_centroid(p: [DVec2; 4]) -> DVec2 {
    let mean = 0.25 * (p[0] + p[1] + p[2] + p[3]);
    let (mut twice_area, mut sum) = (0.0, DVec2::ZERO);
    for k in 0..4 {
        let (a, b) = (p[k] - mean, p[(k + 1) % 4] - mean);
        let cross = a.perp_dot(b);
        twice_area += cross;
        sum += (a + b) * cross;
    }
    if twice_area.abs() > 0.0 {
        mean + sum / (3.0 * twice_area)
    } else {
        mean
    }
}

fn face_figures(face: &Face, [a, b]: [DVec2; 2], centres: &[DVec2]) -> FaceFigures {
    // The owner lies on the left of a → b: the right-hand normal points
    // out of it. Its length is the edge's (the area vector per unit depth).
    let normal = DVec2::new(b.y - a.y, a.x - b.x);
    let centre = 0.5 * (a + b);
    let own = centres[face.owner as usize];
    let to_face = cosine(normal, centre - own);
    match face.neighbour_cell() {
        Some(n) => {
            let nei = centres[n as usize];
            let across = cosine(normal, nei - own);
            FaceFigures {
                orthogonality: Some(across),
                skewness: internal_skewness([a, b], normal, own, nei),
                owner_cosine: to_face.min(across),
                neighbour_cosine: cosine(-normal, centre - nei).min(across),
                centre,
            }
        }
        None => FaceFigures {
            orthogonality: None,
            skewness: boundary_skewness([a, b], normal, own),
            owner_cosine: to_face,
            neighbour_cosine: f64::INFINITY,
            centre,
        },
    }
}

/// The cosine of the angle between u and v (0 if either vanishes).
fn cosine(u: DVec2, v: DVec2) -> f64 {
    let d = u.length() * v.length();
    if d > 0.0 {
        u.dot(v) / d
    } else {
        0.0
    }
}

/// OpenFOAM's skewness of an internal face: the distance from the face
/// centre to where the line between the cell centres crosses the face,
/// over the larger of a fifth of that line and the face's reach in the
/// direction of the miss.
fn internal_skewness(ends: [DVec2; 2], normal: DVec2, own: DVec2, nei: DVec2) -> f64 {
    let d = nei - own;
    skewness(ends, normal, own, d, 0.2 * d.length())
}

/// OpenFOAM's skewness of a boundary face, as if a mirror cell lay beyond
/// it: the tangential offset of the face centre from the cell centre, over
/// the larger of 0.4 times the normal distance and the face's reach.
fn boundary_skewness(ends: [DVec2; 2], normal: DVec2, own: DVec2) -> f64 {
    let centre = 0.5 * (ends[0] + ends[1]);
    let n = normal.normalize_or_zero();
    let d = n * n.dot(centre - own);
    skewness(ends, normal, own, d, 0.4 * d.length())
}

/// |sv| / max(floor, the face's reach along sv), sv being the miss of the
/// line own + t·d at the face (OpenFOAM's tiny guards against division by
/// zero kept).
fn skewness(ends: [DVec2; 2], normal: DVec2, own: DVec2, d: DVec2, floor: f64) -> f64 {
    const ROOT_VSMALL: f64 = 1e-150;
    let centre = 0.5 * (ends[0] + ends[1]);
    let cpf = centre - own;
    let sv = cpf - (normal.dot(cpf) / (normal.dot(d) + ROOT_VSMALL)) * d;
    let dir = sv / (sv.length() + ROOT_VSMALL);
    let reach = ends
        .iter()
        .map(|&p| dir.dot(p - centre).abs())
        .fold(floor + ROOT_VSMALL, f64::max);
    sv.length() / reach
}

/// The running figures of a run of faces.
#[derive(Clone, Copy, Default)]
struct FacePartial {
    internal: usize,
    cosine_sum: f64,
    /// The least orthogonality (kept as its negative, the largest).
    least_cosine: Largest,
    severe: usize,
    errors: usize,
    skewness: Largest,
    highly_skew: usize,
}

impl FacePartial {
    fn add(&mut self, index: usize, f: &FaceFigures) {
        if let Some(c) = f.orthogonality {
            self.internal += 1;
            self.cosine_sum += c;
            self.least_cosine.offer(-c, index, f.centre);
            let past_severe = c < SEVERE_NON_ORTHOGONALITY_DEG.to_radians().cos();
            let error = c <= ORTHOGONALITY_ERROR_COSINE;
            self.severe += usize::from(past_severe && !error);
            self.errors += usize::from(error);
        }
        self.skewness.offer(f.skewness, index, f.centre);
        self.highly_skew += usize::from(f.skewness > MAX_SKEWNESS);
    }

    /// This run followed by `later` (partials are combined in face order).
    fn then(self, later: FacePartial) -> FacePartial {
        FacePartial {
            internal: self.internal + later.internal,
            cosine_sum: self.cosine_sum + later.cosine_sum,
            least_cosine: self.least_cosine.merge(later.least_cosine),
            severe: self.severe + later.severe,
            errors: self.errors + later.errors,
            skewness: self.skewness.merge(later.skewness),
            highly_skew: self.highly_skew + later.highly_skew,
        }
    }

    fn foam_checks(&self) -> FoamChecks {
        let degrees = |cosine: f64| cosine.clamp(-1.0, 1.0).acos().to_degrees();
        let any = self.internal > 0;
        FoamChecks {
            non_orthogonality_max_deg: if any {
                degrees(-self.least_cosine.value)
            } else {
                0.0
            },
            non_orthogonality_avg_deg: if any {
                degrees(self.cosine_sum / self.internal as f64)
            } else {
                0.0
            },
            severely_non_orthogonal_faces: self.severe,
            non_orthogonality_errors: self.errors,
            non_orthogonality_max_at: self.least_cosine.at.to_array(),
            skewness_max: self.skewness.value,
            highly_skew_faces: self.highly_skew,
            skewness_max_at: self.skewness.at.to_array(),
            aspect_ratio_max: 0.0,
            high_aspect_ratio_cells: 0,
            aspect_ratio_max_at: [0.0; 2],
        }
    }
}

/// `checkMesh`'s aspect ratio of a cell of a 2D mesh (`cellClosedness`
/// over the two solution directions): the sums of |x| and |y| components
/// of its side faces' area vectors, the larger over the smaller. The side
/// faces of a quad's prism are its four edges times the depth, which
/// cancels: Σ|Δy| and Σ|Δx| around the quad.
fn aspect_ratio(p: [DVec2; 4]) -> f64 {
    const ROOT_VSMALL: f64 = 1e-150;
    let (mut sx, mut sy) = (0.0, 0.0);
    for corner in 0..4 {
        let d = p[(corner + 1) % 4] - p[corner];
        sx += d.y.abs();
        sy += d.x.abs();
    }
    sx.max(sy) / (sx.min(sy) + ROOT_VSMALL)
}

/// Each cell's area centroid and aspect ratio, in one pass over the cells
/// (both read the same four corners): the centres, the ratios, the
/// largest ratio and the count above [`MAX_ASPECT_RATIO`].
fn centres_and_aspect_ratios(faces: &FaceMesh<'_>) -> (Vec<DVec2>, Vec<f64>, Largest, usize) {
    let point = |i: u32| DVec2::from(faces.point(i));
    let mut centres = vec![DVec2::ZERO; faces.n_cells()];
    let mut ratios = vec![0.0; faces.n_cells()];
    let runs: Vec<(Largest, usize)> = centres
        .par_chunks_mut(RUN)
        .zip(ratios.par_chunks_mut(RUN))
        .enumerate()
        .map(|(k, (centres, ratios))| {
            let (mut worst, mut high) = (Largest::default(), 0);
            for (i, (centre, ratio)) in centres.iter_mut().zip(ratios).enumerate() {
                let c = k * RUN + i;
                let p = faces.cell(c as u32).map(point);
                *centre = area_centroid(p);
                *ratio = aspect_ratio(p);
                worst.offer(*ratio, c, *centre);
                high += usize::from(*ratio > MAX_ASPECT_RATIO);
            }
            (worst, high)
        })
        .collect();
    let (worst, high) = runs
        .into_iter()
        .fold((Largest::default(), 0), |(w, h), (w2, h2)| {
            (w.merge(w2), h + h2)
        });
    (centres, ratios, worst, high)
}

fn fluent_checks(quality: &[f64], centres: &[DVec2]) -> FluentChecks {
    let runs: Vec<(f64, Largest, usize)> = quality
        .par_chunks(RUN)
        .enumerate()
        .map(|(k, run)| {
            let (mut sum, mut worst, mut below) = (0.0, Largest::default(), 0);
            for (i, &q) in run.iter().enumerate() {
                let c = k * RUN + i;
                sum += q;
                worst.offer(-q, c, centres[c]);
                below += usize::from(q < MIN_ORTHOGONAL_QUALITY);
            }
            (sum, worst, below)
        })
        .collect();
    let (sum, worst, below) = runs
        .into_iter()
        .fold((0.0, Largest::default(), 0), |(s, w, b), (s2, w2, b2)| {
            (s + s2, w.merge(w2), b + b2)
        });
    let any = !quality.is_empty();
    FluentChecks {
        orthogonal_quality_min: if any { -worst.value } else { 0.0 },
        orthogonal_quality_avg: if any { sum / quality.len() as f64 } else { 0.0 },
        cells_below_limit: below,
        orthogonal_quality_min_at: worst.at.to_array(),
    }
}

/// The largest value offered and where it is: the first of equals by
/// index, a NaN above any number (so that it shows). The choice is a
/// total order, so the grouping of merges cannot change it.
#[derive(Clone, Copy)]
struct Largest {
    value: f64,
    index: usize,
    at: DVec2,
}

impl Default for Largest {
    fn default() -> Self {
        Largest {
            value: f64::NEG_INFINITY,
            index: usize::MAX,
            at: DVec2::ZERO,
        }
    }
}

impl Largest {
    fn offer(&mut self, value: f64, index: usize, at: DVec2) {
        *self = self.merge(Largest { value, index, at });
    }

    fn merge(self, other: Largest) -> Largest {
        let other_wins = match (self.value.is_nan(), other.value.is_nan()) {
            (true, false) => false,
            (false, true) => true,
            (true, true) => other.index < self.index,
            (false, false) => {
                other.value > self.value || (other.value == self.value && other.index < self.index)
            }
        };
        if other_wins {
            other
        } else {
            self
        }
    }
}

/// A figure for a one-line message: two decimals, or three significant
/// digits in exponent form when huge (a zero-length face's skewness is
/// about 1e150 by OpenFOAM's formula).
fn figure(x: f64) -> String {
    if x.abs() < 1e6 {
        format!("{x:.2}")
    } else {
        format!("{x:.3e}")
    }
}

/// A u64 whose order is the f64's (negative numbers below positive), so
/// that an atomic minimum of keys is the minimum of the numbers, exact in
/// any order of updates.
fn order_key(x: f64) -> u64 {
    let bits = x.to_bits();
    if bits >> 63 == 1 {
        !bits
    } else {
        bits | (1 << 63)
    }
}

fn from_order_key(key: u64) -> f64 {
    f64::from_bits(if key >> 63 == 1 {
        key & !(1 << 63)
    } else {
        !key
    })
}

/// Lowers the cell's figure to `x` if that is lower; a NaN lowers it to
/// NaN for good (key 0, below every number's key and read back as a NaN),
/// so that it shows, as [`Largest`] shows one. Looked at first: a minimum
/// is a loop of compare-and-swaps, and most offers do not lower (each cell
/// hears from each of its faces); the plain load makes those cost a read.
/// The minimum is the same either way.
fn lower(cell: &AtomicU64, x: f64) {
    let key = if x.is_nan() { 0 } else { order_key(x) };
    if key < cell.load(Relaxed) {
        cell.fetch_min(key, Relaxed);
    }
}

/// [`lower`]'s mirror: raises the cell's figure to `x` if that is higher,
/// a NaN for good (the largest key, read back as a NaN).
fn raise(cell: &AtomicU64, x: f64) {
    let key = if x.is_nan() { u64::MAX } else { order_key(x) };
    if key > cell.load(Relaxed) {
        cell.fetch_max(key, Relaxed);
    }
}

/// One check past a solver's limit: which solver, what (the count, the
/// limit, the worst figure and where), whether the solver fails the mesh
/// for it, what that means and what to do.
struct Finding {
    solver: &'static str,
    what: String,
    fails: bool,
    consequence: &'static str,
    remedy: &'static str,
}

impl SolverChecks {
    /// Every check past a solver's limit, each once: `failures` and
    /// `warnings` are two phrasings of these.
    fn findings(&self) -> Vec<Finding> {
        let (foam, fluent) = (&self.openfoam, &self.fluent);
        let place = |[x, y]: [f64; 2]| format!("({x:.3}, {y:.3}) m");
        const FINER: &str = "a finer cell_size or refine_levels near that wall usually mends it";
        let fails_foam = "checkMesh fails the mesh";
        let mut out = Vec::new();
        let mut add = |count: usize, what: String, solver, fails, consequence, remedy| {
            if count > 0 {
                out.push(Finding {
                    solver,
                    what: format!("{count} {what}"),
                    fails,
                    consequence,
                    remedy,
                });
            }
        };
        add(
            foam.highly_skew_faces,
            format!(
                "faces of OpenFOAM skewness above {MAX_SKEWNESS}, worst {} at {}",
                figure(foam.skewness_max),
                place(foam.skewness_max_at)
            ),
            "checkMesh",
            true,
            fails_foam,
            FINER,
        );
        add(
            foam.high_aspect_ratio_cells,
            format!(
                "cells of OpenFOAM aspect ratio above {MAX_ASPECT_RATIO}, worst {} at {}",
                figure(foam.aspect_ratio_max),
                place(foam.aspect_ratio_max_at)
            ),
            "checkMesh",
            true,
            fails_foam,
            "a thicker first layer or finer cells along that wall mends it",
        );
        let worst_angle = format!(
            "worst {:.1}° at {}",
            foam.non_orthogonality_max_deg,
            place(foam.non_orthogonality_max_at)
        );
        add(
            foam.non_orthogonality_errors,
            format!("faces 90° or more off orthogonal, {worst_angle}"),
            "checkMesh",
            true,
            fails_foam,
            FINER,
        );
        add(
            foam.severely_non_orthogonal_faces,
            format!(
                "faces non-orthogonal by more than {SEVERE_NON_ORTHOGONALITY_DEG}°, {worst_angle}"
            ),
            "checkMesh",
            false,
            "checkMesh warns",
            "give OpenFOAM's solver nNonOrthogonalCorrectors and limited laplacian schemes",
        );
        add(
            fluent.cells_below_limit,
            format!(
                "cells of Fluent orthogonal quality below {MIN_ORTHOGONAL_QUALITY}, worst {:.4} at {}",
                fluent.orthogonal_quality_min,
                place(fluent.orthogonal_quality_min_at)
            ),
            "Fluent",
            true,
            "Fluent's mesh check reports them",
            FINER,
        );
        out
    }

    /// The checks a solver fails, one phrase each naming the worst place
    /// (empty if none): `checkMesh`'s skewness above [`MAX_SKEWNESS`],
    /// aspect ratio above [`MAX_ASPECT_RATIO`] and non-orthogonality
    /// errors (about 90° or more), and Fluent's orthogonal quality
    /// below [`MIN_ORTHOGONAL_QUALITY`]. `checkMesh` only warns of the
    /// severe non-orthogonality between 70° and 90°.
    pub fn failures(&self) -> Vec<String> {
        self.findings()
            .into_iter()
            .filter(|f| f.fails)
            .map(|f| format!("{}: {}", f.solver, f.what))
            .collect()
    }

    /// One line for each check a solver will fail or warn about, naming
    /// the worst place and what to do.
    pub fn warnings(&self) -> Vec<String> {
        self.findings()
            .into_iter()
            .map(|f| format!("{}: {}; {}", f.what, f.consequence, f.remedy))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use archmesh_writers::model::{BoundaryEdge, CellZone, Mesh2d, Patch, PatchKind};

    /// A mesh of the given quads (counter-clockwise), every unshared edge
    /// on one wall patch.
    fn mesh_of(points: Vec<[f64; 2]>, cells: Vec<[u32; 4]>) -> Mesh2d {
        let edges: Vec<[u32; 2]> = cells
            .iter()
            .flat_map(|c| (0..4).map(move |k| [c[k], c[(k + 1) % 4]]))
            .collect();
        let boundary = edges
            .iter()
            .filter(|e| !edges.contains(&[e[1], e[0]]))
            .map(|&nodes| BoundaryEdge { nodes, patch: 0 })
            .collect();
        Mesh2d {
            points,
            cell_zone: vec![0; cells.len()],
            cells,
            zones: vec![CellZone {
                name: "fluid".into(),
            }],
            boundary,
            patches: vec![Patch {
                name: "walls".into(),
                kind: PatchKind::Wall,
            }],
            cell_fields: Vec::new(),
        }
    }

    /// Two parallelograms side by side, their sides leaning by θ = 30°:
    /// the line between their centres is horizontal and meets the shared
    /// face at its centre, so that face is θ off orthogonal with no
    /// skewness. A bottom face's centre lies tan θ / 2 beside its cell's
    /// centre, half its length away: skewness tan θ (the largest; a leaning
    /// side's is sin θ cos θ). Every cosine of Fluent's orthogonal quality
    /// is cos θ. Each cell's edges span Σ|Δx| = 2 + 2 tan θ and Σ|Δy| = 2:
    /// aspect ratio 1 + tan θ.
    #[test]
    fn leaning_cells_give_their_angle_by_hand() {
        let s = 30f64.to_radians().tan();
        let at = |i: u32, j: u32| [f64::from(i) + s * f64::from(j), f64::from(j)];
        let points = vec![at(0, 0), at(1, 0), at(2, 0), at(0, 1), at(1, 1), at(2, 1)];
        let model = mesh_of(points, vec![[0, 1, 4, 3], [1, 2, 5, 4]]);
        let c = solver_checks(&model.validate().unwrap());
        let (foam, fluent) = (&c.openfoam, &c.fluent);
        assert_relative_eq!(foam.non_orthogonality_max_deg, 30.0, epsilon = 1e-12);
        assert_relative_eq!(foam.non_orthogonality_avg_deg, 30.0, epsilon = 1e-12);
        assert_relative_eq!(foam.skewness_max, s, epsilon = 1e-12);
        assert_relative_eq!(foam.aspect_ratio_max, 1.0 + s, epsilon = 1e-12);
        assert_relative_eq!(
            fluent.orthogonal_quality_min,
            30f64.to_radians().cos(),
            epsilon = 1e-12
        );
        assert_relative_eq!(
            fluent.orthogonal_quality_avg,
            30f64.to_radians().cos(),
            epsilon = 1e-12
        );
        assert_eq!(
            (
                foam.severely_non_orthogonal_faces,
                foam.highly_skew_faces,
                fluent.cells_below_limit
            ),
            (0, 0, 0)
        );
        assert!(c.warnings().is_empty());
        // Cell by cell: each cell's worst face is the shared one (30°) and
        // its bottom or top face (tan θ), its corners as the mesh's.
        let (_, cells) = checks_and_cell_figures(&model.validate().unwrap());
        for k in 0..2 {
            assert_relative_eq!(cells.non_orthogonality_deg[k], 30.0, epsilon = 1e-12);
            assert_relative_eq!(cells.skewness[k], s, epsilon = 1e-12);
            assert_relative_eq!(cells.aspect_ratio[k], 1.0 + s, epsilon = 1e-12);
            assert_relative_eq!(
                cells.orthogonal_quality[k],
                30f64.to_radians().cos(),
                epsilon = 1e-12
            );
        }
    }

    /// A cell with no internal face has no non-orthogonality (checkMesh
    /// counts its boundary faces as orthogonal), and on a grid of squares
    /// beside one leaning cell only the leaning cell and its neighbours
    /// get an angle; each cell's figures are the largest of its own faces'.
    #[test]
    fn cell_figures_are_each_cells_worst_face() {
        let square = mesh_of(
            vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
            vec![[0, 1, 2, 3]],
        );
        let (c, cells) = checks_and_cell_figures(&square.validate().unwrap());
        assert_eq!(cells.non_orthogonality_deg, vec![0.0]);
        assert_eq!(cells.skewness, vec![0.0]);
        assert_eq!(cells.orthogonal_quality, vec![1.0]);
        assert_eq!(c.openfoam.skewness_max, 0.0);
        // Three unit squares in a row, the right-hand top corner of the
        // last moved up: only the faces of that cell lean.
        let row = mesh_of(
            vec![
                [0.0, 0.0],
                [1.0, 0.0],
                [2.0, 0.0],
                [3.0, 0.0],
                [0.0, 1.0],
                [1.0, 1.0],
                [2.0, 1.0],
                [3.0, 1.5],
            ],
            vec![[0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6]],
        );
        let faces = row.validate().unwrap();
        let (c, cells) = checks_and_cell_figures(&faces);
        // Cells in the writers' order: find them by their centres.
        let centre_x = |k: usize| {
            let p = faces.cell(k as u32).map(|i| DVec2::from(faces.point(i)));
            area_centroid(p).x
        };
        let by_x: Vec<usize> = {
            let mut k: Vec<usize> = (0..3).collect();
            k.sort_by(|&a, &b| centre_x(a).total_cmp(&centre_x(b)));
            k
        };
        let [left, middle, right] = [by_x[0], by_x[1], by_x[2]];
        assert_eq!(
            cells.non_orthogonality_deg[left], 0.0,
            "square beside squares"
        );
        assert!(cells.non_orthogonality_deg[middle] > 1.0);
        assert_eq!(
            cells.non_orthogonality_deg[middle], cells.non_orthogonality_deg[right],
            "their shared face is the only leaning internal face"
        );
        assert_relative_eq!(
            cells.non_orthogonality_deg[right],
            c.openfoam.non_orthogonality_max_deg
        );
        let worst_skew = cells.skewness.iter().copied().fold(0.0, f64::max);
        assert_eq!(worst_skew, c.openfoam.skewness_max);
        let worst_quality = cells
            .orthogonal_quality
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        assert_eq!(worst_quality, c.fluent.orthogonal_quality_min);
        let worst_ratio = cells.aspect_ratio.iter().copied().fold(0.0, f64::max);
        assert_eq!(worst_ratio, c.openfoam.aspect_ratio_max);
    }

    /// A unit square beside a trapezoid over x ∈ [1, 2] rising from height
    /// 1 to 2: the trapezoid's centroid is (14/9, 7/9), so the line from the
    /// square's centre (1/2, 1/2) runs along (19, 5) and meets the shared
    /// face x = 1 at y = 1/2 + 5/38: a miss of 5/38 over the half face
    /// 1/2 (a fifth of the line, 0.22, is less) is a skewness of 5/19, and
    /// the angle is atan(5/19).
    #[test]
    fn a_trapezoid_beside_a_square_skews_their_face_by_hand() {
        let (own, nei) = (
            area_centroid([0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0].map_pairs()),
            area_centroid([1.0, 0.0, 2.0, 0.0, 2.0, 2.0, 1.0, 1.0].map_pairs()),
        );
        assert_relative_eq!(nei.x, 14.0 / 9.0, epsilon = 1e-15);
        assert_relative_eq!(nei.y, 7.0 / 9.0, epsilon = 1e-15);
        let ends = [DVec2::new(1.0, 0.0), DVec2::new(1.0, 1.0)];
        let normal = DVec2::new(1.0, 0.0);
        assert_relative_eq!(
            internal_skewness(ends, normal, own, nei),
            5.0 / 19.0,
            epsilon = 1e-15
        );
        let model = mesh_of(
            vec![
                [0.0, 0.0],
                [1.0, 0.0],
                [2.0, 0.0],
                [0.0, 1.0],
                [1.0, 1.0],
                [2.0, 2.0],
            ],
            vec![[0, 1, 4, 3], [1, 2, 5, 4]],
        );
        let foam = solver_checks(&model.validate().unwrap()).openfoam;
        let angle = (5.0f64 / 19.0).atan().to_degrees();
        assert_relative_eq!(foam.non_orthogonality_max_deg, angle, epsilon = 1e-12);
        assert_relative_eq!(foam.non_orthogonality_avg_deg, angle, epsilon = 1e-12);
    }

    /// A face past checkMesh's skewness limit: the warnings name the
    /// failed check and where it is.
    #[test]
    fn a_face_past_checkmeshs_skewness_limit_is_warned_about() {
        // A square and, beside it, a sliver standing 13 high on the shared
        // face: the line between the centres runs nearly along the face
        // and meets its line 7.33 above the face's middle, over a fifth of
        // the line, 1.54: skewness 4.773071054. The sliver's short top
        // face, 4.3 beside its centre, is worse: 8.665872807. (Both by
        // numpy, as OpenFOAM computes them.)
        let model = mesh_of(
            vec![
                [0.0, 0.0],
                [1.0, 0.0],
                [1.05, 12.0],
                [0.0, 1.0],
                [1.0, 1.0],
                [1.02, 13.0],
            ],
            vec![[0, 1, 4, 3], [1, 2, 5, 4]],
        );
        let c = solver_checks(&model.validate().unwrap());
        assert_relative_eq!(c.openfoam.skewness_max, 8.665872807496507, epsilon = 1e-9);
        let [own, nei] = [
            [0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0],
            [1.0, 0.0, 1.05, 12.0, 1.02, 13.0, 1.0, 1.0],
        ]
        .map(|p| area_centroid(p.map_pairs()));
        let shared = [DVec2::new(1.0, 0.0), DVec2::new(1.0, 1.0)];
        let internal = internal_skewness(shared, DVec2::new(1.0, 0.0), own, nei);
        assert_relative_eq!(internal, 4.773071054117837, epsilon = 1e-9);
        assert_eq!(c.openfoam.highly_skew_faces, 2);
        let lines = c.warnings();
        assert!(
            lines
                .iter()
                .any(|l| l.contains("skewness above 4") && l.contains("checkMesh fails")),
            "{lines:?}"
        );
    }

    /// A 1 m × 0.5 mm cell lying flat has an aspect ratio of 2000, past
    /// checkMesh's 1000 (warned, and a failure); the same cell turned by 45°
    /// spans as much in x as in y, so checkMesh's measure gives it 1.
    #[test]
    fn a_flat_sliver_fails_checkmeshs_aspect_ratio_and_a_diagonal_one_does_not() {
        let flat = mesh_of(
            vec![[0.0, 0.0], [1.0, 0.0], [1.0, 5e-4], [0.0, 5e-4]],
            vec![[0, 1, 2, 3]],
        );
        let c = solver_checks(&flat.validate().unwrap());
        assert_relative_eq!(c.openfoam.aspect_ratio_max, 2000.0, epsilon = 1e-6);
        assert_eq!(c.openfoam.high_aspect_ratio_cells, 1);
        assert!(c
            .warnings()
            .iter()
            .any(|w| w.contains("aspect ratio above 1000")));
        assert!(c
            .failures()
            .iter()
            .any(|f| f.contains("aspect ratio above 1000")));
        let (u, n) = (
            DVec2::new(1.0, 1.0) / 2f64.sqrt(),
            DVec2::new(-1.0, 1.0) / 2f64.sqrt(),
        );
        let corners = [DVec2::ZERO, u, u + 5e-4 * n, 5e-4 * n].map(|p| p.to_array());
        let turned = mesh_of(corners.to_vec(), vec![[0, 1, 2, 3]]);
        let c = solver_checks(&turned.validate().unwrap());
        assert_relative_eq!(c.openfoam.aspect_ratio_max, 1.0, epsilon = 1e-12);
        assert_eq!(c.openfoam.high_aspect_ratio_cells, 0);
    }

    /// checkMesh's split of the faces past 70°: a cosine above SMALL
    /// (1e-15) is severe, a warning; at or below it an error, a failure
    /// (89.99999999999994° for a cosine of 1e-15 itself, so not "≥ 90°").
    #[test]
    fn faces_past_70_degrees_are_severe_and_from_90_errors() {
        let mut partial = FacePartial::default();
        let face = |c: f64| FaceFigures {
            orthogonality: Some(c),
            skewness: 0.0,
            owner_cosine: c,
            neighbour_cosine: c,
            centre: DVec2::ZERO,
        };
        for (i, c) in [0.9, 0.2, 2e-15, 1e-15, 0.0, -0.1].into_iter().enumerate() {
            partial.add(i, &face(c));
        }
        let foam = partial.foam_checks();
        assert_eq!(
            (
                foam.severely_non_orthogonal_faces,
                foam.non_orthogonality_errors
            ),
            (2, 3)
        );
        assert_relative_eq!(
            foam.non_orthogonality_max_deg,
            (-0.1f64).acos().to_degrees()
        );
        let checks = SolverChecks {
            openfoam: foam,
            fluent: fluent_checks(&[0.5], &[DVec2::ZERO]),
        };
        assert!(checks
            .failures()
            .iter()
            .any(|f| f.contains("3 faces 90° or more off orthogonal")));
        assert!(checks
            .warnings()
            .iter()
            .any(|w| w.contains("checkMesh fails the mesh")));
    }

    /// Figures that overflow (corners about 1e155 apart: their products
    /// pass 1e308) are NaN, and a NaN shows in the cells' figures as in the
    /// whole mesh's, never hidden by a minimum or maximum.
    #[test]
    fn a_nan_figure_shows_cell_by_cell() {
        let big = 1e155;
        let points = [
            [0.0, 0.0],
            [1.0, 0.0],
            [2.0, 0.0],
            [0.0, 1.0],
            [1.0, 1.0],
            [2.0, 1.3],
        ]
        .map(|[x, y]| [x * big, y * big]);
        let model = mesh_of(points.to_vec(), vec![[0, 1, 4, 3], [1, 2, 5, 4]]);
        let (c, cells) = checks_and_cell_figures(&model.validate().unwrap());
        assert!(c.openfoam.skewness_max.is_nan(), "{:?}", c.openfoam);
        assert!(
            cells.skewness.iter().any(|s| s.is_nan()),
            "{:?}",
            cells.skewness
        );
        let nan_in = |v: &[f64]| v.iter().any(|x| x.is_nan());
        assert_eq!(
            nan_in(&cells.orthogonal_quality),
            c.fluent.orthogonal_quality_min.is_nan()
        );
        assert_eq!(
            nan_in(&cells.non_orthogonality_deg),
            c.openfoam.non_orthogonality_max_deg.is_nan()
        );
    }

    /// Same figures, to the bit, on one thread and on two.
    #[test]
    fn the_checks_do_not_depend_on_the_thread_count() {
        let n = 120u32;
        let id = |i: u32, j: u32| j * (n + 1) + i;
        let points = (0..=n)
            .flat_map(|j| {
                (0..=n).map(move |i| {
                    let wobble = 0.2 * (f64::from(i * 7 + j * 13) * 0.37).sin();
                    [f64::from(i) + wobble, f64::from(j) + 0.5 * wobble]
                })
            })
            .collect();
        let cells = (0..n)
            .flat_map(|j| {
                (0..n).map(move |i| [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)])
            })
            .collect();
        let model = mesh_of(points, cells);
        let on = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| checks_and_cell_figures(&model.validate().unwrap()))
        };
        let (one, two) = (on(1), on(2));
        assert_eq!(format!("{one:?}"), format!("{two:?}"));
        assert!(one.0.openfoam.non_orthogonality_max_deg > 1.0);
    }

    trait Pairs {
        fn map_pairs(self) -> [DVec2; 4];
    }

    impl Pairs for [f64; 8] {
        fn map_pairs(self) -> [DVec2; 4] {
            std::array::from_fn(|k| DVec2::new(self[2 * k], self[2 * k + 1]))
        }
    }
}
