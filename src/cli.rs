//! Command-line parsing (clap). The structs here are turned into typed
//! settings by `into_settings`; nothing below the CLI sees a raw flag.

use crate::case::{read_case, CaseFile};
use crate::settings::{resolve, Overrides, RunSettings};
use crate::ArchmeshError;
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "archmesh",
    version,
    about = "All-quad CFD meshes with y+-sized boundary layers from 2D architectural drawings"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// Print nothing but errors.
    #[arg(long, short, global = true)]
    pub quiet: bool,
    /// Print stage diagnostics and warnings in full.
    #[arg(long, short, global = true)]
    pub verbose: bool,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Mesh a case file (.toml) or an image.
    Mesh(MeshArgs),
}

#[derive(Debug, Args)]
pub struct MeshArgs {
    /// A case file (case.toml) or an image (PNG, JPEG, BMP, TIFF, PGM).
    pub input: PathBuf,
    /// Output directory. Default: out/<input stem> (for a case file, its folder's name).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Metres per pixel (required with an image).
    #[arg(long)]
    pub pixel_size: Option<f64>,
    /// Isovalue α on the 0–255 scale: fluid where F ≥ α. Default 128.
    #[arg(long)]
    pub isovalue: Option<f64>,
    /// Starting quadtree level: cells of 2^LEVEL pixels. Default: the coarsest that keeps the topology.
    #[arg(long)]
    pub level: Option<u32>,
    /// Starting cell size in metres (instead of --level).
    #[arg(long)]
    pub cell_size: Option<f64>,
    /// Refinement levels at the wall (each divides the size by 3). Default 2.
    #[arg(long)]
    pub refine_levels: Option<u32>,
    /// Wall element size in metres (decides the refinement levels).
    #[arg(long)]
    pub wall_cell_size: Option<f64>,
    /// Smoothing sweeps. Default 10.
    #[arg(long)]
    pub smoothing_iterations: Option<u32>,
    /// Outputs, comma separated: msh, foam, vtu, vtk. Default msh,foam,vtu.
    #[arg(long, value_delimiter = ',')]
    pub formats: Option<Vec<String>>,
    /// Also write mesh_binary.msh (Fluent binary sections 3010/2013).
    #[arg(long)]
    pub fluent_binary: bool,
}

impl MeshArgs {
    /// Reads the case file (if any) and applies the flags over it.
    pub fn into_settings(self) -> Result<RunSettings, ArchmeshError> {
        let is_case = self
            .input
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
        let overrides = Overrides {
            pixel_size: self.pixel_size,
            isovalue: self.isovalue,
            level: self.level,
            cell_size: self.cell_size,
            refine_levels: self.refine_levels,
            wall_cell_size: self.wall_cell_size,
            smoothing_iterations: self.smoothing_iterations,
            formats: self.formats,
            fluent_binary: self.fluent_binary,
            out_dir: self.out,
        };
        if is_case {
            let case = read_case(&self.input)?;
            let dir = self.input.parent().map(PathBuf::from).unwrap_or_default();
            let stem = dir
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "case".into());
            let image = case.image.clone().ok_or_else(|| ArchmeshError::Case {
                path: self.input.clone(),
                why: "key `image` is missing; give the drawing's path relative to the case file"
                    .into(),
            })?;
            resolve(case, Some(dir), image, &stem, overrides)
        } else {
            let stem = self
                .input
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "mesh".into());
            resolve(CaseFile::default(), None, self.input, &stem, overrides)
        }
    }
}
