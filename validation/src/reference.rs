//! `cases/<name>/reference.json`: the paper's figures for a case, each with
//! its source, our own tighter targets, the runs to make, and the committed
//! regression figures of our own with their tolerances.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// (avg, std, max, min) as the paper's tables give them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stats4 {
    pub avg: f64,
    pub std: f64,
    pub max: f64,
    pub min: f64,
}

/// One row of the paper's Table 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Table1Row {
    pub aspect_ratio: Stats4,
    pub skew_angle: Stats4,
    pub scaled_jacobian: Stats4,
    pub condition_number: Stats4,
}

/// The paper's first-layer sizing of the case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperSizing {
    pub source: String,
    /// m/s.
    pub velocity: f64,
    /// kg/m³.
    pub density: f64,
    /// Pa·s.
    pub viscosity: f64,
    pub yplus: f64,
    /// The paper's first-layer thickness, m.
    pub first_layer_height: f64,
    /// The reference length we use for Re (the paper gives none), m.
    pub length: f64,
    /// Natural convection: the paper's β (1/K), ΔT (K) and height x (m)
    /// of u = √(2 g β ΔT x).
    #[serde(default)]
    pub buoyancy: Option<Buoyancy>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Buoyancy {
    pub beta_paper: f64,
    pub delta_t: f64,
    pub height: f64,
}

/// The paper's y+ distribution on the first layer (Fig. 7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YplusBins {
    pub source: String,
    pub faces: u32,
    pub below_30: u32,
    pub between_30_300: u32,
    pub above_300: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Paper {
    pub source: String,
    pub table1: Table1Row,
    pub table2_skew_angle: Stats4,
    pub sizing: PaperSizing,
    #[serde(default)]
    pub fig7: Option<YplusBins>,
}

/// Our own targets (the boundary-layer issue's acceptance figures).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Targets {
    pub min_scaled_jacobian: f64,
    pub bl_skew_within_10deg: f64,
    pub bl_skew_within_5deg: f64,
    pub first_height_within_5pct: f64,
}

/// A run of the case: the case file as it is, or with another layer count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    pub name: String,
    #[serde(default)]
    pub layers: Option<u32>,
    /// Also write the runnable OpenFOAM case (for the nightly CFD run).
    #[serde(default)]
    pub openfoam_case: bool,
    /// Target y+ in place of the case's (the same sizing inputs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yplus: Option<f64>,
    /// The paper's layer mode: [steps, step size] per layer, the first at
    /// the wall (replaces the case's layers).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paper_steps: Option<Vec<(u32, f64)>>,
    /// Layers on the ground too (`boundary_layer.frame_walls`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub frame_walls: bool,
}

/// Our figures for one run, as last acknowledged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Regression {
    pub cells: usize,
    pub scaled_jacobian_min: f64,
    pub skew_angle_min: f64,
    pub skew_angle_max: f64,
    pub condition_number_max: f64,
    pub bl_skew_within_5deg: f64,
    pub bl_skew_within_10deg: f64,
    pub first_height_within_5pct: f64,
    /// `checkMesh`'s worst non-orthogonality, degrees (`solver_checks`).
    pub non_orthogonality_max_deg: f64,
    /// `checkMesh`'s max skewness.
    pub skewness_max: f64,
    /// Fluent's minimum orthogonal quality.
    pub orthogonal_quality_min: f64,
    /// The paper's mode: mean thickness of the first layer, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_layer_mean: Option<f64>,
}

/// How far a run may drift from its regression figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerances {
    /// Relative, on the cell count.
    pub cells: f64,
    /// Absolute, on the dimensionless metrics and shares.
    pub metric: f64,
    /// Absolute, degrees.
    pub angle: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    pub case: String,
    pub paper: Paper,
    pub targets: Targets,
    pub runs: Vec<RunSpec>,
    pub tolerances: Tolerances,
    /// By run name.
    #[serde(default)]
    pub regression: BTreeMap<String, Regression>,
}

#[derive(Debug, thiserror::Error)]
pub enum ReferenceError {
    #[error("{path}: cannot read it ({source})")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Parse {
        path: String,
        source: serde_json::Error,
    },
}

pub fn read(path: &Path) -> Result<Reference, ReferenceError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ReferenceError::Read {
        path: name.clone(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| ReferenceError::Parse { path: name, source })
}

/// The paper's Reichstag sizing, for the tests.
#[cfg(test)]
pub fn reichstag_sizing() -> PaperSizing {
    PaperSizing {
        source: String::new(),
        velocity: 4.0,
        density: 1.138,
        viscosity: 1.79e-5,
        yplus: 30.0,
        first_layer_height: 4.72e-4,
        length: 137.0,
        buoyancy: None,
    }
}
