//! The checks of one run: the paper's Table 1/2 bounds, our own targets and
//! the regression figures. Paper bounds and regressions fail the
//! validation; our targets are reported met or missed.

use crate::reference::{Reference, Regression};
use archmesh::layers::LayerReport;
use archmesh::quality::PaperStats;
use archmesh::solver_checks::SolverChecks;
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Kind {
    /// A bound from the paper's tables; failing it fails the validation.
    Paper,
    /// Our own tighter target; reported.
    Target,
    /// Drift from the committed figures; failing it fails the validation.
    Regression,
}

#[derive(Debug, Clone, Serialize)]
pub struct Check {
    pub kind: Kind,
    pub name: String,
    pub ours: f64,
    pub bound: String,
    pub pass: bool,
}

/// What a run produced, as the checks see it.
#[derive(Debug, Clone, Serialize)]
pub struct Figures {
    pub cells: usize,
    pub quality: PaperStats,
    pub boundary_layer: Option<LayerReport>,
    pub solver_checks: SolverChecks,
}

impl Figures {
    pub fn regression(&self) -> Regression {
        let bl = self.boundary_layer.as_ref();
        Regression {
            cells: self.cells,
            scaled_jacobian_min: self.quality.scaled_jacobian.min,
            skew_angle_min: self.quality.skew_angle.min,
            skew_angle_max: self.quality.skew_angle.max,
            condition_number_max: self.quality.condition_number.max,
            bl_skew_within_5deg: bl.map_or(0.0, |b| b.skew_within_5deg),
            bl_skew_within_10deg: bl.map_or(0.0, |b| b.skew_within_10deg),
            first_height_within_5pct: bl.map_or(0.0, |b| b.first_height.within_5pct),
            non_orthogonality_max_deg: self.solver_checks.openfoam.non_orthogonality_max_deg,
            skewness_max: self.solver_checks.openfoam.skewness_max,
            orthogonal_quality_min: self.solver_checks.fluent.orthogonal_quality_min,
            first_layer_mean: bl.and_then(|b| b.paper_steps.first()).map(|t| t.mean),
        }
    }
}

fn at_least(kind: Kind, name: &str, ours: f64, bound: f64) -> Check {
    one_sided(kind, name, ours, bound, true)
}

fn at_most(kind: Kind, name: &str, ours: f64, bound: f64) -> Check {
    one_sided(kind, name, ours, bound, false)
}

fn one_sided(kind: Kind, name: &str, ours: f64, bound: f64, lower: bool) -> Check {
    Check {
        kind,
        name: name.into(),
        ours,
        bound: format!("{} {bound}", if lower { "≥" } else { "≤" }),
        pass: if lower { ours >= bound } else { ours <= bound },
    }
}

fn near(name: &str, ours: f64, reference: f64, tolerance: f64) -> Check {
    Check {
        kind: Kind::Regression,
        name: name.into(),
        ours,
        bound: format!("{reference:.4} ± {tolerance:.4}"),
        pass: (ours - reference).abs() <= tolerance,
    }
}

pub fn check_run(reference: &Reference, run: &str, f: &Figures) -> Vec<Check> {
    let t1 = &reference.paper.table1;
    let q = &f.quality;
    let mut out = vec![
        at_least(
            Kind::Paper,
            "min scaled Jacobian (Table 1 min)",
            q.scaled_jacobian.min,
            t1.scaled_jacobian.min,
        ),
        at_most(
            Kind::Paper,
            "max condition number (Table 1 max)",
            q.condition_number.max,
            t1.condition_number.max,
        ),
        at_least(
            Kind::Paper,
            "min skew angle, degrees (Table 1 min)",
            q.skew_angle.min,
            t1.skew_angle.min,
        ),
        at_most(
            Kind::Paper,
            "max skew angle, degrees (Table 1 max)",
            q.skew_angle.max,
            t1.skew_angle.max,
        ),
        at_least(
            Kind::Target,
            "min scaled Jacobian",
            q.scaled_jacobian.min,
            reference.targets.min_scaled_jacobian,
        ),
    ];
    if let Some(bl) = &f.boundary_layer {
        let t = &reference.targets;
        out.extend([
            at_least(
                Kind::Paper,
                "BL skew within 90±10° (paper > 60 %)",
                bl.skew_within_10deg,
                0.6,
            ),
            at_least(
                Kind::Paper,
                "BL skew within 90±5° (paper > 50 %)",
                bl.skew_within_5deg,
                0.5,
            ),
            at_least(
                Kind::Target,
                "BL skew within 90±10°",
                bl.skew_within_10deg,
                t.bl_skew_within_10deg,
            ),
            at_least(
                Kind::Target,
                "BL skew within 90±5°",
                bl.skew_within_5deg,
                t.bl_skew_within_5deg,
            ),
        ]);
        // The paper's mode sets no height: its thickness is reported.
        if bl.paper_steps.is_empty() {
            out.push(at_least(
                Kind::Target,
                "first layer within ±5 % of the target",
                bl.first_height.within_5pct,
                t.first_height_within_5pct,
            ));
        }
    }
    out.extend(regression_checks(reference, run, f));
    out
}

fn regression_checks(reference: &Reference, run: &str, f: &Figures) -> Vec<Check> {
    let Some(r) = reference.regression.get(run) else {
        return vec![Check {
            kind: Kind::Regression,
            name: "committed regression figures".into(),
            ours: f64::NAN,
            bound: "none in reference.json: acknowledge with --acknowledge".into(),
            pass: false,
        }];
    };
    let tol = &reference.tolerances;
    let now = f.regression();
    let cells_tol = (tol.cells * r.cells as f64).max(1.0);
    let mut out = vec![
        near("cells", now.cells as f64, r.cells as f64, cells_tol),
        near(
            "min scaled Jacobian",
            now.scaled_jacobian_min,
            r.scaled_jacobian_min,
            tol.metric,
        ),
        near(
            "min skew angle",
            now.skew_angle_min,
            r.skew_angle_min,
            tol.angle,
        ),
        near(
            "max skew angle",
            now.skew_angle_max,
            r.skew_angle_max,
            tol.angle,
        ),
        near(
            "max condition number",
            now.condition_number_max,
            r.condition_number_max,
            tol.metric,
        ),
        near(
            "BL skew within 90±5°",
            now.bl_skew_within_5deg,
            r.bl_skew_within_5deg,
            tol.metric,
        ),
        near(
            "BL skew within 90±10°",
            now.bl_skew_within_10deg,
            r.bl_skew_within_10deg,
            tol.metric,
        ),
        near(
            "first layer within ±5 %",
            now.first_height_within_5pct,
            r.first_height_within_5pct,
            tol.metric,
        ),
        near(
            "max non-orthogonality (checkMesh), °",
            now.non_orthogonality_max_deg,
            r.non_orthogonality_max_deg,
            tol.angle,
        ),
        // Relative above 1, like the metrics below it.
        near(
            "max skewness (checkMesh)",
            now.skewness_max,
            r.skewness_max,
            tol.metric * r.skewness_max.max(1.0),
        ),
        near(
            "min orthogonal quality (Fluent)",
            now.orthogonal_quality_min,
            r.orthogonal_quality_min,
            tol.metric,
        ),
    ];
    // The paper's mode: its first-layer thickness, relative like the cells.
    if let (Some(now), Some(then)) = (now.first_layer_mean, r.first_layer_mean) {
        out.push(near("first layer mean, m", now, then, tol.cells * then));
    }
    out
}

/// Paper bounds and regressions fail; targets do not.
pub fn failing(checks: &[Check]) -> impl Iterator<Item = &Check> {
    checks.iter().filter(|c| !c.pass && c.kind != Kind::Target)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::{Paper, Stats4, Table1Row, Targets, Tolerances};
    use archmesh::quality::Stats;

    fn stats(min: f64, max: f64) -> Stats {
        Stats {
            avg: 0.5 * (min + max),
            std: 0.0,
            max,
            min,
        }
    }

    fn reference() -> Reference {
        let s = |min, max| Stats4 {
            avg: 0.0,
            std: 0.0,
            max,
            min,
        };
        Reference {
            case: "t".into(),
            paper: Paper {
                source: String::new(),
                table1: Table1Row {
                    aspect_ratio: s(0.02, 1.0),
                    skew_angle: s(26.23, 150.03),
                    scaled_jacobian: s(0.21, 1.0),
                    condition_number: s(1.0, 4.67),
                },
                table2_skew_angle: s(26.86, 147.31),
                sizing: crate::reference::reichstag_sizing(),
                fig7: None,
            },
            targets: Targets {
                min_scaled_jacobian: 0.7,
                bl_skew_within_10deg: 0.9,
                bl_skew_within_5deg: 0.8,
                first_height_within_5pct: 0.95,
            },
            runs: Vec::new(),
            tolerances: Tolerances {
                cells: 0.02,
                metric: 0.02,
                angle: 1.0,
            },
            regression: Default::default(),
        }
    }

    fn figures(cells: usize, sj_min: f64) -> Figures {
        Figures {
            cells,
            quality: PaperStats {
                aspect_ratio: stats(0.01, 1.0),
                skew_angle: stats(40.0, 140.0),
                scaled_jacobian: stats(sj_min, 1.0),
                condition_number: stats(1.0, 2.0),
            },
            boundary_layer: None,
            solver_checks: SolverChecks {
                openfoam: archmesh::solver_checks::FoamChecks {
                    non_orthogonality_max_deg: 30.0,
                    non_orthogonality_avg_deg: 5.0,
                    severely_non_orthogonal_faces: 0,
                    non_orthogonality_errors: 0,
                    non_orthogonality_max_at: [0.0, 0.0],
                    skewness_max: 1.0,
                    highly_skew_faces: 0,
                    skewness_max_at: [0.0, 0.0],
                    aspect_ratio_max: 2.0,
                    high_aspect_ratio_cells: 0,
                    aspect_ratio_max_at: [0.0, 0.0],
                },
                fluent: archmesh::solver_checks::FluentChecks {
                    orthogonal_quality_min: 0.6,
                    orthogonal_quality_avg: 0.9,
                    cells_below_limit: 0,
                    orthogonal_quality_min_at: [0.0, 0.0],
                },
            },
        }
    }

    #[test]
    fn a_missed_target_is_reported_but_a_drift_fails() {
        let mut r = reference();
        r.regression
            .insert("run".into(), figures(1000, 0.6).regression());
        // SJ 0.6 misses our 0.7 target but keeps the paper's 0.21 bound;
        // 1010 cells is within 2 %.
        let checks = check_run(&r, "run", &figures(1010, 0.6));
        assert!(checks.iter().any(|c| c.kind == Kind::Target && !c.pass));
        assert_eq!(failing(&checks).count(), 0);
        // 1100 cells drifts by 10 %: a regression failure.
        let checks = check_run(&r, "run", &figures(1100, 0.6));
        let failed: Vec<_> = failing(&checks).map(|c| c.name.as_str()).collect();
        assert_eq!(failed, ["cells"]);
        // Below the paper's minimum scaled Jacobian: a paper failure.
        let checks = check_run(&r, "run", &figures(1000, 0.1));
        assert!(failing(&checks).any(|c| c.kind == Kind::Paper));
    }

    /// A face of skewness 1.2 where 1.0 was acknowledged (20 %, past the
    /// 2 % allowed) fails, as a worse orthogonal quality does; a skewness
    /// within 2 % does not.
    #[test]
    fn a_drift_of_the_solver_checks_fails() {
        let mut r = reference();
        r.regression
            .insert("run".into(), figures(1000, 0.6).regression());
        let with = |skew: f64, quality: f64| {
            let mut f = figures(1000, 0.6);
            f.solver_checks.openfoam.skewness_max = skew;
            f.solver_checks.fluent.orthogonal_quality_min = quality;
            check_run(&r, "run", &f)
        };
        assert_eq!(failing(&with(1.015, 0.6)).count(), 0);
        let failed = |checks: Vec<Check>| -> Vec<String> {
            failing(&checks).map(|c| c.name.clone()).collect()
        };
        assert_eq!(failed(with(1.2, 0.6)), ["max skewness (checkMesh)"]);
        assert_eq!(failed(with(1.0, 0.5)), ["min orthogonal quality (Fluent)"]);
    }

    #[test]
    fn a_run_without_regression_figures_fails() {
        let checks = check_run(&reference(), "new", &figures(1000, 0.6));
        assert!(failing(&checks).any(|c| c.kind == Kind::Regression));
    }
}
