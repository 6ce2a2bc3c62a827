//! Meshing one run of a case through the archmesh library, into
//! `OUT/<case>/<run>/` (the same files `archmesh mesh` writes).

use crate::checks::Figures;
use crate::reference::RunSpec;
use archmesh::paper_layers::PaperStep;
use archmesh::settings::{from_case_file, Overrides};
use std::path::Path;

pub fn mesh_run(case_dir: &Path, spec: &RunSpec, out: &Path) -> Result<Figures, String> {
    let overrides = Overrides {
        out_dir: Some(out.to_path_buf()),
        layers: spec.layers,
        yplus: spec.yplus,
        openfoam_case: spec.openfoam_case,
        frame_wall_layers: spec.frame_walls,
        fluent_binary: true,
        paper_steps: spec.paper_steps.as_ref().map(|steps| {
            steps
                .iter()
                .map(|&(steps, step_size)| PaperStep { steps, step_size })
                .collect()
        }),
        ..Default::default()
    };
    let settings =
        from_case_file(&case_dir.join("case.toml"), overrides).map_err(|e| e.to_string())?;
    let outcome = archmesh::run::run_mesh(&settings, &mut ()).map_err(|e| e.to_string())?;
    let r = outcome.report;
    Ok(Figures {
        cells: r.cells,
        quality: r.quality.paper,
        boundary_layer: r.boundary_layer,
        solver_checks: r
            .solver_checks
            .ok_or("the run wrote no face list, so it has no solver checks")?,
    })
}
