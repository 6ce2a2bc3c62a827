//! Meshing one run of a case through the archmesh library, into
//! `OUT/<case>/<run>/` (the same files `archmesh mesh` writes).

use crate::checks::Figures;
use crate::reference::RunSpec;
use archmesh::settings::{resolve, Overrides};
use std::path::Path;

pub fn mesh_run(case_dir: &Path, spec: &RunSpec, out: &Path) -> Result<Figures, String> {
    let case_file = case_dir.join("case.toml");
    let case = archmesh::case::read_case(&case_file).map_err(|e| e.to_string())?;
    let image = case
        .image
        .clone()
        .ok_or_else(|| format!("{}: key `image` is missing", case_file.display()))?;
    let stem = case_dir
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "case".into());
    let overrides = Overrides {
        out_dir: Some(out.to_path_buf()),
        layers: spec.layers,
        openfoam_case: spec.openfoam_case,
        fluent_binary: true,
        ..Default::default()
    };
    let settings = resolve(case, Some(case_dir.to_path_buf()), image, &stem, overrides)
        .map_err(|e| e.to_string())?;
    let outcome = archmesh::run::run_mesh(&settings, &mut ()).map_err(|e| e.to_string())?;
    let r = outcome.report;
    Ok(Figures {
        cells: r.cells,
        quality: r.quality.paper,
        boundary_layer: r.boundary_layer,
    })
}
