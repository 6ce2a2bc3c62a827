//! archmesh-validation: the paper's two demonstrations rerun and checked.
//!
//! For each case folder with a `reference.json`: the first-layer sizing is
//! recomputed from the paper's physical inputs (`sizing`), every run the
//! reference lists is meshed through the archmesh library (`runs`), and its
//! figures are checked against the paper's Table 1/2 bounds, our own
//! targets and the committed regression figures (`checks`). The result is
//! `report.md` and `report.json` (`report`). The independent VTK checks and
//! the CFD run live in `scripts/` and are driven by `scripts/nightly`.
#![forbid(unsafe_code)]
pub mod checks;
pub mod reference;
pub mod report;
pub mod runs;
pub mod sizing;

use std::path::{Path, PathBuf};

/// Options of one validation.
#[derive(Debug, Clone)]
pub struct ValidateOptions {
    /// Case folders, each with `case.toml` and `reference.json`.
    pub cases: Vec<PathBuf>,
    /// Output folder: `<out>/<case>/<run>/`, `report.md`, `report.json`.
    pub out: PathBuf,
    /// Rewrite each reference's regression figures with this run's.
    pub acknowledge: bool,
}

/// Runs everything; the report says what passed.
pub fn validate(opts: &ValidateOptions) -> Result<report::Report, String> {
    let mut cases = Vec::new();
    for dir in &opts.cases {
        cases.push(validate_case(dir, &opts.out, opts.acknowledge)?);
    }
    let passed = cases
        .iter()
        .flat_map(|c| &c.runs)
        .all(|r| checks::failing(&r.checks).next().is_none());
    Ok(report::Report { passed, cases })
}

fn validate_case(dir: &Path, out: &Path, acknowledge: bool) -> Result<report::CaseResult, String> {
    let ref_path = dir.join("reference.json");
    let mut reference = reference::read(&ref_path).map_err(|e| e.to_string())?;
    let sizing = sizing::rerun(&reference.paper.sizing)
        .map_err(|e| format!("{}: paper.sizing: {e}", ref_path.display()))?;
    let mut runs = Vec::new();
    for spec in reference.runs.clone() {
        let run_dir = out.join(&reference.case).join(&spec.name);
        let figures = runs::mesh_run(dir, &spec, &run_dir)
            .map_err(|e| format!("{} run `{}`: {e}", reference.case, spec.name))?;
        if acknowledge {
            reference
                .regression
                .insert(spec.name.clone(), figures.regression());
        }
        let checks = checks::check_run(&reference, &spec.name, &figures);
        runs.push(report::RunResult {
            name: spec.name.clone(),
            figures,
            checks,
        });
    }
    if acknowledge {
        let text = serde_json::to_string_pretty(&reference).map_err(|e| e.to_string())? + "\n";
        std::fs::write(&ref_path, text).map_err(|e| format!("{}: {e}", ref_path.display()))?;
    }
    Ok(report::CaseResult {
        case: reference.case.clone(),
        paper_source: reference.paper.source.clone(),
        sizing_source: reference.paper.sizing.source.clone(),
        sizing,
        runs,
        reference: Some(reference),
    })
}

/// Writes `report.md` and `report.json` into `out`.
pub fn write_report(report: &report::Report, out: &Path) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let json = serde_json::to_string_pretty(report).map_err(|e| e.to_string())?;
    for (name, text) in [
        ("report.md", report::markdown(report)),
        ("report.json", json),
    ] {
        let path = out.join(name);
        let tmp = out.join(format!(".{name}.tmp"));
        std::fs::write(&tmp, text).map_err(|e| format!("{}: {e}", tmp.display()))?;
        std::fs::rename(&tmp, &path).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}
