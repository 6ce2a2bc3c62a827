//! The one error type of the library. Each variant names the file, key or
//! value at fault and says what to do; `main` prints it on one line.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ArchmeshError {
    #[error("{}: {why}", path.display())]
    Image { path: PathBuf, why: String },
    #[error("{}: {why}", path.display())]
    Case { path: PathBuf, why: String },
    #[error("option `{key}`: {why}")]
    Option { key: String, why: String },
    #[error("{}: cannot write ({source}); choose a writable output directory with --out", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("the mesh failed its invariants after stage `{stage}`: {defect}")]
    Defect {
        stage: &'static str,
        defect: crate::mesh::MeshDefect,
    },
    #[error("{0}")]
    Model(String),
    /// The mesh would fail a solver's own check and the run was asked to
    /// refuse such meshes (`require_solver_checks`); nothing is written.
    #[error("{0}")]
    SolverChecks(String),
    #[error("{0}")]
    Geometry(String),
}
