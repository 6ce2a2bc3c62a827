//! Command-line parsing (clap). The structs here are turned into typed
//! settings by `into_settings`; nothing below the CLI sees a raw flag.

use archmesh::case::CaseFile;
use archmesh::paper_layers::PaperStep;
use archmesh::settings::{from_case_file, resolve, Overrides, RunSettings};
use archmesh::ArchmeshError;
use archmesh_writers::foam::FoamFormat;
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::{Path, PathBuf};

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
    #[arg(long, short, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
    /// Print stage diagnostics and warnings in full.
    #[arg(long, short, global = true)]
    pub verbose: bool,
}

impl Cli {
    /// Parses the flags. Clap checks a conflict between global flags only
    /// where both stand on one side of the command (`-q mesh … -v` passed
    /// it), so the pair is checked here too.
    pub fn parse_checked() -> Result<Self, clap::Error> {
        let cli = Self::try_parse()?;
        if cli.quiet && cli.verbose {
            return Err(<Self as clap::CommandFactory>::command().error(
                clap::error::ErrorKind::ArgumentConflict,
                "the argument '--quiet' cannot be used with '--verbose'",
            ));
        }
        Ok(cli)
    }
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Mesh a case file (.toml) or an image.
    Mesh(MeshArgs),
    /// First-cell height for a target y+ (flat-plate skin-friction chain).
    Yplus(YplusArgs),
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct YplusArgs {
    /// Reference velocity U, m/s.
    #[arg(long)]
    pub velocity: f64,
    /// Reference length L for Re (e.g. the building length), m.
    #[arg(long)]
    pub length: f64,
    /// Target y+ at the first cell centre.
    #[arg(long)]
    pub yplus: f64,
    /// Density ρ, kg/m³ (with --viscosity).
    #[arg(long, requires = "viscosity", conflicts_with = "fluid")]
    pub density: Option<f64>,
    /// Dynamic viscosity μ, Pa·s (with --density).
    #[arg(long, requires = "density")]
    pub viscosity: Option<f64>,
    /// A fluid preset instead of --density/--viscosity: `air`.
    #[arg(long, requires = "temperature")]
    pub fluid: Option<String>,
    /// Temperature of the preset fluid, K.
    #[arg(long)]
    pub temperature: Option<f64>,
    /// Skin-friction correlation: schlichting (default), white, power-law, blasius.
    #[arg(long, default_value = "schlichting")]
    pub correlation: String,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

impl YplusArgs {
    /// The typed sizing input.
    pub fn into_input(self) -> Result<archmesh::yplus::YplusInput, ArchmeshError> {
        use archmesh::yplus::{Correlation, Fluid, YplusInput};
        let correlation: Correlation =
            self.correlation
                .parse()
                .map_err(|e| ArchmeshError::Option {
                    key: "correlation".into(),
                    why: format!("{e}"),
                })?;
        let fluid = match (
            self.density,
            self.viscosity,
            self.fluid.as_deref(),
            self.temperature,
        ) {
            (Some(_), Some(_), None, Some(_)) => {
                return Err(ArchmeshError::Option {
                    key: "temperature".into(),
                    why: "is for --fluid air; with --density and --viscosity it would not be used, so leave it out".into(),
                })
            }
            (Some(density), Some(viscosity), None, None) => Fluid::Given { density, viscosity },
            (None, None, Some("air"), Some(t)) => Fluid::air(t),
            (None, None, Some(other), _) => {
                return Err(ArchmeshError::Option {
                    key: "fluid".into(),
                    why: format!(
                    "`{other}` is not a known fluid; use `air` or give --density and --viscosity"
                ),
                })
            }
            _ => {
                return Err(ArchmeshError::Option {
                    key: "fluid".into(),
                    why: "give --density and --viscosity, or --fluid air --temperature K".into(),
                })
            }
        };
        Ok(YplusInput {
            velocity: self.velocity,
            length: self.length,
            yplus: self.yplus,
            fluid,
            correlation,
        })
    }
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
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
    /// Smoothing sweeps, before and after refinement. Default 10 before,
    /// 6 after (10 in the paper's layer mode).
    #[arg(long)]
    pub smoothing_iterations: Option<u32>,
    /// Outputs, comma separated: msh, foam, vtu, vtk. Default msh,foam,vtu.
    // Set, not the Vec default Append: a second --formats is refused
    // rather than joined to the first.
    #[arg(long, value_delimiter = ',', action = clap::ArgAction::Set)]
    pub formats: Option<Vec<String>>,
    /// Also write mesh_binary.msh (Fluent binary sections 3010/2013).
    #[arg(long)]
    pub fluent_binary: bool,
    /// Encoding of the OpenFOAM polyMesh lists. Default binary.
    #[arg(long, value_enum)]
    pub foam_format: Option<FoamFormatArg>,
    /// Boundary layers: first-layer height in metres (overrides the case's y+ sizing).
    #[arg(long)]
    pub first_height: Option<f64>,
    /// Boundary layers: target y+ at the first cell centre (sized with the case's velocity, length and fluid).
    #[arg(long)]
    pub yplus: Option<f64>,
    /// Boundary layers: number of layers. Default 10.
    #[arg(long)]
    pub layers: Option<u32>,
    /// Boundary layers: growth ratio. Default 1.2.
    #[arg(long)]
    pub growth: Option<f64>,
    /// Boundary layers, the paper's mode: STEPS:SIZE per layer, the first at
    /// the wall (e.g. 500:0.001,800:0.01). Each layer's thickness comes from
    /// that many smoothing steps moving points SIZE of the way (0–1).
    #[arg(long, value_delimiter = ',', value_parser = parse_paper_step, action = clap::ArgAction::Set)]
    pub paper_steps: Option<Vec<PaperStep>>,
    /// Boundary layers on the frame sides whose patch is a wall (the ground) too, not only on the solids.
    #[arg(long)]
    pub frame_wall_layers: bool,
    /// Write a runnable OpenFOAM case (fields, properties, solver settings from the case's [openfoam] table).
    #[arg(long)]
    pub openfoam_case: bool,
    /// Refuse (exit 3, nothing written) a mesh that OpenFOAM's checkMesh or Fluent's orthogonal quality check would fail, instead of writing it with warnings.
    #[arg(long)]
    pub require_solver_checks: bool,
    /// Keep the starting cell size when the mesh fails the solvers' checks, instead of building it again from cells half the size.
    #[arg(long)]
    pub keep_start_cell: bool,
    /// Extend to the ambient domain: the case's [extension], or 5H upstream, 15H downstream, 5H above.
    #[arg(long, conflicts_with = "no_extend")]
    pub extend: bool,
    /// Keep the drawing's frame even if the case has an [extension] table.
    #[arg(long)]
    pub no_extend: bool,
    /// Refuse runs estimated above this many cells. Default 20000000.
    #[arg(long)]
    pub max_cells: Option<u64>,
}

impl MeshArgs {
    /// Reads the case file (if any) and applies the flags over it.
    pub fn into_settings(self) -> Result<RunSettings, ArchmeshError> {
        refuse_unreadable_kind(&self.input)?;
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
            foam_format: self.foam_format.map(FoamFormatArg::format),
            out_dir: self.out,
            first_height: self.first_height,
            yplus: self.yplus,
            layers: self.layers,
            growth: self.growth,
            paper_steps: self.paper_steps,
            frame_wall_layers: self.frame_wall_layers,
            openfoam_case: self.openfoam_case,
            require_solver_checks: self.require_solver_checks,
            keep_start_cell: self.keep_start_cell,
            extend: self.extend,
            no_extend: self.no_extend,
            max_cells: self.max_cells,
        };
        if is_case {
            from_case_file(&self.input, overrides)
        } else if overrides.openfoam_case {
            Err(ArchmeshError::Option {
                key: "openfoam-case".into(),
                why: "needs a case file: the OpenFOAM case takes its flow (solver, inlet velocity, viscosity) from a case's [openfoam] and [boundary_layer] tables, and an image has none; write a case.toml that names the drawing (cases/reichstag/case.toml is one)".into(),
            })
        } else {
            let stem = self
                .input
                .file_stem()
                .map(std::ffi::OsStr::to_os_string)
                .unwrap_or_else(|| "mesh".into());
            resolve(CaseFile::default(), None, self.input, &stem, overrides)
        }
    }
}

/// Refuses an INPUT that is a directory, or a file that is neither a case
/// file (by its `.toml` ending) nor an image by its first bytes, before
/// any option is asked for (an image needs `--pixel-size`). A missing file
/// is left to the reader, which names it.
fn refuse_unreadable_kind(input: &Path) -> Result<(), ArchmeshError> {
    let bad = |why: &str| {
        Err(ArchmeshError::Image {
            path: input.to_path_buf(),
            why: why.into(),
        })
    };
    if input.is_dir() {
        return bad("is a directory; give a case file (.toml) or a drawing");
    }
    let is_toml = input
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    let guessed = image::ImageReader::open(input).and_then(|r| r.with_guessed_format());
    match guessed {
        Ok(reader) if !is_toml && reader.format().is_none() => bad(
            "is neither a case file (a case file's name ends in .toml) nor an image archmesh reads (PNG, JPEG, BMP, TIFF, PGM)",
        ),
        _ => Ok(()),
    }
}

/// One `STEPS:SIZE` of `--paper-steps`.
fn parse_paper_step(s: &str) -> Result<PaperStep, String> {
    let (steps, size) = s
        .split_once(':')
        .ok_or_else(|| format!("`{s}` is not STEPS:SIZE, e.g. 600:0.01"))?;
    Ok(PaperStep {
        steps: steps
            .trim()
            .parse()
            .map_err(|_| format!("`{steps}` in `{s}` is not a whole number of steps"))?,
        step_size: size
            .trim()
            .parse()
            .map_err(|_| format!("`{size}` in `{s}` is not a step size"))?,
    })
}

/// `--foam-format`: the polyMesh's encoding.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum FoamFormatArg {
    Ascii,
    Binary,
}

impl FoamFormatArg {
    fn format(self) -> FoamFormat {
        match self {
            FoamFormatArg::Ascii => FoamFormat::Ascii,
            FoamFormatArg::Binary => FoamFormat::Binary,
        }
    }
}
