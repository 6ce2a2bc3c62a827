//! Tests of `archmesh::quality`: hand-computed shapes, the VTK fixture,
//! invariances, statistics and the deterministic reduction.
use archmesh::quality::{
    self, corner_sines, mesh_quality, mesh_quality_with, quad_quality, skew_within, stats_of,
    stats_of_subset, try_mesh_quality, vertex_scaled_jacobian, Metric, QualityOptions, METRIC_MAX,
};
use glam::DVec2;
use proptest::prelude::*;

fn v(x: f64, y: f64) -> DVec2 {
    DVec2::new(x, y)
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

macro_rules! assert_close {
    ($a:expr, $b:expr, $tol:expr) => {{
        let (a, b): (f64, f64) = ($a, $b);
        assert!(close(a, b, $tol), "{} = {a}, expected {b}", stringify!($a));
    }};
}

#[test]
fn unit_square_is_ideal() {
    let q = quad_quality([v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)]);
    assert_eq!(q.aspect_ratio, 1.0);
    assert_close!(q.skew_angle, 90.0, 1e-12);
    assert_eq!(q.scaled_jacobian, 1.0);
    assert_eq!(q.condition_number, 1.0);
    assert_eq!(q.max_edge_ratio, 1.0);
    assert_eq!(q.skew, 0.0);
    assert_close!(q.verdict_scaled_jacobian, 1.0, 1e-15);
    assert_close!(q.verdict_condition, 1.0, 1e-15);
}

#[test]
fn rectangle_2x1() {
    // X1 = P1+P2-P0-P3 = (4,0), X2 = P2+P3-P0-P1 = (0,2): AR = 2/4, edge ratio 2.
    // Right angles: SJ 1, paper κ = 1/sin 90° = 1.
    // Verdict condition at any corner: (|a|²+|b|²)/(2·area) = (4+1)/(2·2) = 1.25.
    let q = quad_quality([v(0.0, 0.0), v(2.0, 0.0), v(2.0, 1.0), v(0.0, 1.0)]);
    assert_close!(q.aspect_ratio, 0.5, 1e-15);
    assert_close!(q.max_edge_ratio, 2.0, 1e-15);
    assert_close!(q.skew_angle, 90.0, 1e-12);
    assert_close!(q.skew, 0.0, 1e-15);
    assert_close!(q.scaled_jacobian, 1.0, 1e-15);
    assert_close!(q.verdict_scaled_jacobian, 1.0, 1e-15);
    assert_close!(q.condition_number, 1.0, 1e-15);
    assert_close!(q.verdict_condition, 1.25, 1e-15);
}

#[test]
fn rhombus_60_degrees() {
    // P0=(0,0) P1=(1,0) P2=(1.5,√3/2) P3=(0.5,√3/2), unit edges, angles 60/120/60/120.
    // X1 = (1+1.5-0.5, 0) = (2,0); X2 = (1.5+0.5-1, √3) = (1,√3), |X2| = 2.
    // AR = 1, edge ratio 1; X̂1·X̂2 = 2/4 = 0.5 → skew angle 60°, skew 0.5.
    // All corner sines √3/2 → SJ = 0.8660…, paper κ = 2/√3 = 1.1547…;
    // Verdict condition (1+1)/(2·sin60°) = 2/√3 too (unit edges).
    let h = 3f64.sqrt() / 2.0;
    let q = quad_quality([v(0.0, 0.0), v(1.0, 0.0), v(1.5, h), v(0.5, h)]);
    assert_close!(q.aspect_ratio, 1.0, 1e-15);
    assert_close!(q.max_edge_ratio, 1.0, 1e-15);
    assert_close!(q.skew_angle, 60.0, 1e-12);
    assert_close!(q.skew, 0.5, 1e-15);
    assert_close!(q.scaled_jacobian, h, 1e-15);
    assert_close!(q.verdict_scaled_jacobian, h, 1e-15);
    assert_close!(q.condition_number, 1.0 / h, 1e-15);
    assert_close!(q.verdict_condition, 1.0 / h, 1e-15);
    // Relabelling the corners by one maps the skew angle α to 180° − α.
    let r = quad_quality([v(1.0, 0.0), v(1.5, h), v(0.5, h), v(0.0, 0.0)]);
    assert_close!(r.skew_angle, 120.0, 1e-12);
}

#[test]
fn isosceles_trapezoid() {
    // (0,0) (4,0) (3,2) (1,2). X1 = (4+3-1, 0) = (6,0), X2 = (3+1-4, 4) = (0,4):
    // AR = 4/6, edge ratio 1.5, skew angle 90°, skew 0.
    // Corner P0: a=(4,0), b=(1,2): a×b = 8, |a||b| = 4√5 → sin = 2/√5.
    // Corner P1: a=(-1,2), b=(-4,0): 8/(4√5). P2: a=(-2,0), b=(1,-2): 4/(2√5).
    // P3: a=(-1,-2), b=(2,0): 4/(2√5). All 2/√5 = 0.894427… → κ = √5/2.
    // Verdict condition: P0,P1: (16+5)/(2·8) = 1.3125; P2,P3: (4+5)/(2·4) = 1.125.
    let q = quad_quality([v(0.0, 0.0), v(4.0, 0.0), v(3.0, 2.0), v(1.0, 2.0)]);
    let s = 2.0 / 5f64.sqrt();
    assert_close!(q.aspect_ratio, 4.0 / 6.0, 1e-15);
    assert_close!(q.max_edge_ratio, 1.5, 1e-15);
    assert_close!(q.skew_angle, 90.0, 1e-12);
    assert_close!(q.skew, 0.0, 1e-15);
    assert_close!(q.scaled_jacobian, s, 1e-15);
    assert_close!(q.verdict_scaled_jacobian, s, 1e-15);
    assert_close!(q.condition_number, 1.0 / s, 1e-15);
    assert_close!(q.verdict_condition, 1.3125, 1e-15);
    for c in corner_sines([v(0.0, 0.0), v(4.0, 0.0), v(3.0, 2.0), v(1.0, 2.0)]) {
        assert_close!(c, s, 1e-15);
    }
}

#[test]
fn paper_condition_is_inverse_sine_of_worst_corner() {
    // With normalised edges J = [â b̂]: |J|_F² = 1 + 1 and det J = sin θ, so the
    // normalised Frobenius condition number is (1+1)/(2 sin θ) = 1/sin θ.
    // The paper's Table 1 pairs: max κ 4.67 ↔ min SJ 0.21, 2.85 ↔ 0.35.
    for (kappa, sj_rounded) in [(4.67, 0.21), (2.85, 0.35)] {
        let theta = (1.0f64 / kappa).asin();
        let p = [
            v(0.0, 0.0),
            v(1.0, 0.0),
            v(1.0 + theta.cos(), theta.sin()),
            v(theta.cos(), theta.sin()),
        ];
        let q = quad_quality(p);
        assert_close!(q.condition_number, kappa, 1e-12);
        assert_close!(q.scaled_jacobian, 1.0 / kappa, 1e-12);
        assert_eq!((q.scaled_jacobian * 100.0).round() / 100.0, sj_rounded);
    }
}

#[test]
fn inverted_and_degenerate_quads() {
    // Clockwise square: the paper metrics (orientation as given) see it inverted,
    // Verdict measures against the centre normal and calls it ideal.
    let q = quad_quality([v(0.0, 0.0), v(0.0, 1.0), v(1.0, 1.0), v(1.0, 0.0)]);
    assert_close!(q.scaled_jacobian, -1.0, 1e-15);
    assert_eq!(q.condition_number, METRIC_MAX);
    assert_close!(q.verdict_scaled_jacobian, 1.0, 1e-15);
    assert_close!(q.verdict_condition, 1.0, 1e-15);
    // All four corners at one point: nothing is NaN.
    let p = v(1.0, 1.0);
    let q = quad_quality([p, p, p, p]);
    for m in Metric::ALL {
        assert!(!m.of(&q).is_nan(), "{m:?} is NaN");
    }
    assert_eq!(q.aspect_ratio, 0.0);
    assert_eq!(q.skew_angle, 90.0);
    assert_eq!(q.scaled_jacobian, 0.0);
    assert_eq!(q.condition_number, METRIC_MAX);
}

// ---------------------------------------------------------------------------
// Agreement with VTK (fixture written by scripts/make_vtk_quality_fixture.py)
// ---------------------------------------------------------------------------

fn from_bits(x: &serde_json::Value) -> f64 {
    f64::from_bits(u64::from_str_radix(x.as_str().unwrap(), 16).unwrap())
}

#[test]
fn verdict_metrics_match_vtk_fixture() {
    let text = include_str!("data/vtk_quad_quality.json");
    let doc: serde_json::Value = serde_json::from_str(text).expect("fixture parses");
    let quads = doc["quads"].as_array().expect("quads array");
    assert!(quads.len() >= 200);
    let mut worst = 0.0f64;
    let mut random = 0;
    for (i, r) in quads.iter().enumerate() {
        // Exact bit patterns (a JSON float parser need not round correctly,
        // which matters for small quads far from the origin).
        let c = r["corners_bits"].as_array().unwrap();
        let p: Vec<DVec2> = c
            .iter()
            .map(|xy| v(from_bits(&xy[0]), from_bits(&xy[1])))
            .collect();
        let p = [p[0], p[1], p[2], p[3]];
        let q = quad_quality(p);
        let kind = r["kind"].as_str().unwrap();
        for (name, ours) in [
            ("max_edge_ratio", q.max_edge_ratio),
            ("skew", q.skew),
            ("scaled_jacobian", q.verdict_scaled_jacobian),
            ("condition", q.verdict_condition),
        ] {
            let vtk = from_bits(&r[format!("{name}_bits")]);
            let err = (ours - vtk).abs() / vtk.abs().max(1.0);
            worst = worst.max(err);
            assert!(
                err <= 1e-9,
                "quad {i} ({kind}) {name}: ours {ours}, VTK {vtk}, corners {p:?}"
            );
        }
        if kind == "random_convex" {
            random += 1;
            // On valid counter-clockwise quads the paper's and Verdict's scaled
            // Jacobians coincide, κ = 1/SJ and AR = 1/edge ratio.
            assert!(close(q.scaled_jacobian, q.verdict_scaled_jacobian, 1e-9));
            assert!(close(q.condition_number, 1.0 / q.scaled_jacobian, 1e-12));
            assert!(close(q.aspect_ratio, 1.0 / q.max_edge_ratio, 1e-9));
            assert!(close((q.skew_angle.to_radians().cos()).abs(), q.skew, 1e-9));
        }
    }
    assert!(random >= 200);
    eprintln!("worst relative difference to VTK: {worst:e}");
    assert!(worst <= 1e-12, "worst relative difference {worst:e}");
}

// ---------------------------------------------------------------------------
// Invariance
// ---------------------------------------------------------------------------

fn convex_quad(ang: [f64; 4], rad: [f64; 4], stretch: f64) -> Option<[DVec2; 4]> {
    let mut a = ang;
    a.sort_by(f64::total_cmp);
    let p = [0, 1, 2, 3].map(|k| v(rad[k] * a[k].cos() * stretch, rad[k] * a[k].sin()));
    let convex = (0..4).all(|k| {
        let e0 = p[(k + 1) % 4] - p[k];
        let e1 = p[(k + 2) % 4] - p[(k + 1) % 4];
        e0.perp_dot(e1) > 1e-3
    });
    convex.then_some(p)
}

proptest! {
    #[test]
    fn metrics_invariant_under_similarity(
        ang in prop::array::uniform4(0.0..std::f64::consts::TAU),
        rad in prop::array::uniform4(0.3f64..1.0),
        stretch in 0.2f64..5.0,
        tx in -100.0f64..100.0, ty in -100.0f64..100.0,
        rot in 0.0..std::f64::consts::TAU,
        scale in 0.01f64..100.0,
    ) {
        let Some(p) = convex_quad(ang, rad, stretch) else { return Ok(()); };
        let (s, c) = rot.sin_cos();
        let map = |x: DVec2| v(c * x.x - s * x.y, s * x.x + c * x.y) * scale + v(tx, ty);
        let a = quad_quality(p);
        let b = quad_quality(p.map(map));
        for m in Metric::ALL {
            let (x, y) = (m.of(&a), m.of(&b));
            prop_assert!(close(x, y, 1e-8), "{:?}: {} vs {}", m, x, y);
        }
    }
}

// ---------------------------------------------------------------------------
// Meshes, statistics, determinism
// ---------------------------------------------------------------------------

/// An `nx × ny` grid of unit cells, optionally with interior points jittered.
fn grid(nx: usize, ny: usize, jitter: f64) -> (Vec<DVec2>, Vec<[u32; 4]>) {
    let mut pts = Vec::new();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for j in 0..=ny {
        for i in 0..=nx {
            let interior = i > 0 && j > 0 && i < nx && j < ny;
            let (dx, dy) = if interior {
                (jitter * rnd(), jitter * rnd())
            } else {
                (0.0, 0.0)
            };
            pts.push(v(i as f64 + dx, j as f64 + dy));
        }
    }
    let id = |i: usize, j: usize| (j * (nx + 1) + i) as u32;
    let mut quads = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            quads.push([id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (pts, quads)
}

#[test]
fn regular_grid_report() {
    let (pts, quads) = grid(3, 2, 0.0);
    let r = mesh_quality(&pts, &quads);
    assert_eq!(r.cells, 6);
    assert_eq!(r.inverted_cells, 0);
    assert_eq!(r.per_cell.len(), 6);
    assert_eq!(r.paper.aspect_ratio.avg, 1.0);
    assert_eq!(r.paper.aspect_ratio.std, 0.0);
    assert_eq!(r.paper.scaled_jacobian.min, 1.0);
    assert_eq!(r.paper.condition_number.max, 1.0);
    assert_eq!(r.verdict.max_edge_ratio.max, 1.0);
    assert_eq!(r.vertex_scaled_jacobian_min, 1.0);
    assert!(r.vertex_scaled_jacobian.iter().all(|&x| x == 1.0));
    assert_eq!(r.histograms.skew_angle.counts.iter().sum::<u64>(), 6);
    assert_eq!(r.histograms.skew_angle.edges.len(), 21);

    let json = serde_json::to_value(&r).unwrap();
    for m in [
        "aspect_ratio",
        "skew_angle",
        "scaled_jacobian",
        "condition_number",
    ] {
        for s in ["avg", "std", "max", "min"] {
            assert!(json["quality"][m][s].is_number(), "quality.{m}.{s}");
        }
    }
    for m in ["max_edge_ratio", "skew", "scaled_jacobian", "condition"] {
        for s in ["avg", "std", "max", "min"] {
            assert!(
                json["quality_verdict"][m][s].is_number(),
                "quality_verdict.{m}.{s}"
            );
        }
    }
    assert!(json.get("per_cell").is_none());
}

#[test]
fn vertex_scaled_jacobian_is_min_of_incident_corners() {
    let (pts, quads) = grid(6, 5, 0.4);
    let vsj = vertex_scaled_jacobian(&pts, &quads);
    // Hand check at one interior vertex: the minimum over the four incident
    // quads' corners at that vertex.
    let centre = 2 * 7 + 3; // (i=3, j=2)
    let mut expect = f64::INFINITY;
    for q in &quads {
        if let Some(k) = q.iter().position(|&x| x == centre as u32) {
            let s = corner_sines(q.map(|i| pts[i as usize]));
            expect = expect.min(s[k]);
        }
    }
    assert_eq!(vsj[centre], expect);
    // A corner vertex of the domain belongs to a single quad corner (90°).
    assert_close!(vsj[0], 1.0, 1e-15);
    let r = mesh_quality(&pts, &quads);
    assert_eq!(r.vertex_scaled_jacobian_min, r.paper.scaled_jacobian.min);
    // The report's per-vertex values come from the metrics' own pass.
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&r.vertex_scaled_jacobian), bits(&vsj));
    // An unused point is NaN and does not affect the minimum.
    let mut pts2 = pts.clone();
    pts2.push(v(100.0, 100.0));
    let vsj2 = vertex_scaled_jacobian(&pts2, &quads);
    assert!(vsj2.last().unwrap().is_nan());
}

#[test]
fn stats_values_and_empty() {
    let s = stats_of(&[1.0, 2.0, 3.0, 4.0]);
    assert_eq!(s.avg, 2.5);
    assert_close!(s.std, 1.25f64.sqrt(), 1e-15); // population: √(Σ(x−2.5)²/4)
    assert_eq!(s.min, 1.0);
    assert_eq!(s.max, 4.0);
    let e = stats_of(&[]);
    assert_eq!((e.avg, e.std, e.min, e.max), (0.0, 0.0, 0.0, 0.0));
}

#[test]
fn subset_stats_and_skew_fractions() {
    let h = 3f64.sqrt() / 2.0;
    // Three cells: a square (90°), a 60° rhombus, a square again.
    let pts = vec![
        v(0.0, 0.0),
        v(1.0, 0.0),
        v(1.0, 1.0),
        v(0.0, 1.0),
        v(10.0, 0.0),
        v(11.0, 0.0),
        v(11.5, h),
        v(10.5, h),
    ];
    let quads = vec![[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 2, 3]];
    let r = mesh_quality(&pts, &quads);
    let s = stats_of_subset(&r.per_cell, &[1, 2], Metric::SkewAngle);
    assert_close!(s.avg, 75.0, 1e-12);
    assert_close!(s.std, 15.0, 1e-12);
    assert_close!(s.min, 60.0, 1e-12);
    // Out-of-range indices are ignored.
    let s2 = stats_of_subset(&r.per_cell, &[1, 2, 99], Metric::SkewAngle);
    assert_eq!(s, s2);
    assert_close!(skew_within(&r.per_cell, None, 5.0), 2.0 / 3.0, 1e-15);
    assert_close!(skew_within(&r.per_cell, Some(&[1]), 10.0), 0.0, 0.0);
    assert_close!(skew_within(&r.per_cell, Some(&[1, 2]), 30.5), 1.0, 0.0);
    assert_eq!(skew_within(&r.per_cell, Some(&[]), 5.0), 0.0);
    let ps = quality::paper_stats(&r.per_cell, Some(&[0, 2]));
    assert_close!(ps.skew_angle.avg, 90.0, 1e-12);
}

#[test]
fn reduction_is_bit_identical_across_thread_counts() {
    let (pts, quads) = grid(300, 200, 0.5);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| mesh_quality(&pts, &quads))
    };
    let a = run(1);
    let b = run(3);
    let bits = |r: &quality::QualityReport| {
        let mut v = Vec::new();
        for s in [
            r.paper.aspect_ratio,
            r.paper.skew_angle,
            r.paper.scaled_jacobian,
            r.paper.condition_number,
            r.verdict.max_edge_ratio,
            r.verdict.skew,
            r.verdict.scaled_jacobian,
            r.verdict.condition,
        ] {
            v.extend([s.avg, s.std, s.max, s.min].map(f64::to_bits));
        }
        v
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.histograms, b.histograms);
    // And the chunked mean is the plain mean to rounding.
    let plain: f64 =
        a.per_cell.iter().map(|q| q.aspect_ratio).sum::<f64>() / a.per_cell.len() as f64;
    assert_close!(a.paper.aspect_ratio.avg, plain, 1e-12);
}

#[test]
fn options_and_errors() {
    let (pts, quads) = grid(2, 2, 0.2);
    let r = mesh_quality_with(&pts, &quads, &QualityOptions { histogram_bins: 0 });
    assert!(r.histograms.aspect_ratio.counts.is_empty());
    assert_eq!(QualityOptions::default().histogram_bins, 20);
    let err = try_mesh_quality(&pts, &[[0, 1, 2, 99]], &QualityOptions::default()).unwrap_err();
    assert_eq!(err.point, 99);
    assert!(err.to_string().contains("99"));
    // Among many quads, the first bad quad and its first bad corner.
    let mut many = vec![[0u32, 1, 2, 3]; 200_000];
    many[150_000] = [0, 77, 1, 2];
    many[70_001] = [0, 1, 500, 300];
    let err = try_mesh_quality(&pts, &many, &QualityOptions::default()).unwrap_err();
    assert_eq!((err.quad, err.point), (70_001, 500));
    let empty = mesh_quality(&[], &[]);
    assert_eq!(empty.cells, 0);
    assert_eq!(empty.vertex_scaled_jacobian_min, 0.0);
    assert_eq!(Metric::MaxEdgeRatio.array_name(), "verdict_max_edge_ratio");
}
