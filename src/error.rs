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

/// A number as an error message shows it: six significant digits, in
/// exponent form when it is very large or very small (1e308 as `1e308`,
/// not 309 digits; 0.1 m over 1 m/px as `0.1`, not `0.09999999999999999`).
pub fn shown(v: f64) -> String {
    if !v.is_finite() || v == 0.0 {
        return format!("{v}");
    }
    let rounded: f64 = format!("{v:.5e}").parse().unwrap_or(v);
    if (1e-4..1e9).contains(&rounded.abs()) {
        format!("{rounded}")
    } else {
        format!("{rounded:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::shown;

    #[test]
    fn numbers_are_shown_short() {
        assert_eq!(shown(1e308), "1e308");
        assert_eq!(shown(0.1 / 1.0000000000000002), "0.1");
        assert_eq!(shown(0.09999999999999999), "0.1");
        assert_eq!(shown(4.0), "4");
        assert_eq!(shown(-2.5e-7), "-2.5e-7");
        assert_eq!(shown(123456789.0), "123457000");
        assert_eq!(shown(f64::NAN), "NaN");
        assert_eq!(shown(f64::INFINITY), "inf");
        assert_eq!(shown(0.0), "0");
    }
}
