//! Typed settings of one `archmesh mesh` run: the case file's values, then
//! the command-line overrides, turned into each stage's options. The
//! library below this point never sees raw flags or TOML.

use crate::case::{CaseFile, ExtensionTable, ExtentValue};
use crate::error::shown;
use crate::extend::{ExtendOptions, Extent};
use crate::field::{FieldOptions, Selection};
use crate::layers::LayerOptions;
use crate::output::OutputOptions;
use crate::paper_layers::PaperStep;
use crate::patches::PatchOptions;
use crate::pipeline::CoreOptions;
use crate::yplus::{size_first_cell, Correlation, Fluid, YplusInput, YplusResult};
use crate::ArchmeshError;
use std::path::PathBuf;

/// Everything a run needs.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RunSettings {
    pub image: PathBuf,
    pub title: String,
    pub field: FieldOptions,
    pub core: CoreOptions,
    pub patches: PatchOptions,
    pub output: OutputOptions,
    pub out_dir: PathBuf,
    /// Boundary layers; `first_height` None means none.
    pub layers: LayerOptions,
    /// The y+ sizing the first height came from, if any.
    pub yplus: Option<YplusResult>,
    /// Extension to the ambient domain; None keeps the drawing's frame.
    pub extension: Option<ExtendOptions>,
}

/// Overrides given on the command line (None = keep the case value).
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub pixel_size: Option<f64>,
    pub isovalue: Option<f64>,
    pub level: Option<u32>,
    pub cell_size: Option<f64>,
    pub refine_levels: Option<u32>,
    pub wall_cell_size: Option<f64>,
    pub smoothing_iterations: Option<u32>,
    pub formats: Option<Vec<String>>,
    pub fluent_binary: bool,
    /// The polyMesh's encoding (replaces the case's `output.foam_format`).
    pub foam_format: Option<archmesh_writers::foam::FoamFormat>,
    pub out_dir: Option<PathBuf>,
    pub first_height: Option<f64>,
    /// Target y+ (replaces the case's `boundary_layer.yplus`; the case's
    /// velocity, length and fluid still size the layer).
    pub yplus: Option<f64>,
    pub layers: Option<u32>,
    pub growth: Option<f64>,
    /// The paper's layer mode (replaces the case's `paper_steps`).
    pub paper_steps: Option<Vec<crate::paper_layers::PaperStep>>,
    /// Layers on the frame's wall sides too (sets the case's
    /// `boundary_layer.frame_walls`).
    pub frame_wall_layers: bool,
    /// Write the runnable OpenFOAM case.
    pub openfoam_case: bool,
    /// Refuse a mesh a solver's own check fails (sets the case's
    /// `output.require_solver_checks`).
    pub require_solver_checks: bool,
    /// Keep the starting cell when the checks fail (see
    /// `CoreOptions::finer_on_failed_checks`).
    pub keep_start_cell: bool,
    pub max_cells: Option<u64>,
    /// Extend to the ambient domain (the case's [extension] or the defaults).
    pub extend: bool,
    /// Keep the drawing's frame even if the case has [extension].
    pub no_extend: bool,
}

/// Reads a case file and merges it with the overrides: the image is
/// relative to the case file, the run is named after its folder.
pub fn from_case_file(path: &std::path::Path, o: Overrides) -> Result<RunSettings, ArchmeshError> {
    let case = crate::case::read_case(path)?;
    let dir = path.parent().map(PathBuf::from).unwrap_or_default();
    let stem = run_name(&dir);
    let image = case
        .image
        .clone()
        // Blank (spaces) counts as empty unless a file has that name.
        .filter(|i| !i.to_string_lossy().trim().is_empty() || dir.join(i).is_file())
        .ok_or_else(|| ArchmeshError::Case {
            path: path.to_path_buf(),
            why:
                "key `image` is missing or blank; give the drawing's path relative to the case file"
                    .into(),
        })?;
    resolve(case, Some(dir), image, &stem, o)
}

/// A case's run is named after the folder its file is in, resolved, so that
/// `case.toml`, `./case.toml` and `../case.toml` are named after theirs too;
/// "case" when it has no name (the root).
fn run_name(dir: &std::path::Path) -> std::ffi::OsString {
    let dir = if dir.as_os_str().is_empty() {
        std::path::Path::new(".")
    } else {
        dir
    };
    std::fs::canonicalize(dir)
        .ok()
        .as_deref()
        .and_then(std::path::Path::file_name)
        .map(std::ffi::OsStr::to_os_string)
        .unwrap_or_else(|| "case".into())
}

/// Merges a case (or a bare image) with the overrides.
pub fn resolve(
    case: CaseFile,
    case_dir: Option<PathBuf>,
    image: PathBuf,
    // The OS's name, not a lossy string: two names that differ only in
    // bytes that are not UTF-8 get two output folders.
    stem: &std::ffi::OsStr,
    o: Overrides,
) -> Result<RunSettings, ArchmeshError> {
    let image = match case_dir {
        Some(dir) => dir.join(image),
        None => image,
    };
    let pixel_size = o
        .pixel_size
        .or(case.pixel_size)
        .ok_or_else(|| ArchmeshError::Option {
            key: "pixel_size".into(),
            why: "is required: give --pixel-size METRES_PER_PIXEL or `pixel_size` in the case file"
                .into(),
        })?;
    let f = &case.field;
    let tolerance = f.color_tolerance.unwrap_or(40.0);
    if f.color_tolerance.is_some() && f.fluid_color.is_none() && f.solid_color.is_none() {
        return Err(ArchmeshError::Option {
            key: "field.color_tolerance".into(),
            why: "is set, but neither fluid_color nor solid_color is; give one, or leave the tolerance out".into(),
        });
    }
    let selection = match (f.fluid_color, f.solid_color) {
        (Some(_), Some(_)) => {
            return Err(ArchmeshError::Option {
                key: "field.fluid_color".into(),
                why: "and field.solid_color are both set; give only one".into(),
            })
        }
        (Some(rgb), None) => Selection::FluidColor { rgb, tolerance },
        (None, Some(rgb)) => Selection::SolidColor { rgb, tolerance },
        (None, None) => Selection::Luminance,
    };
    let field = FieldOptions {
        pixel_size,
        isovalue: o.isovalue.or(f.isovalue).unwrap_or(128.0),
        selection,
        smoothing_sigma: f.smoothing_sigma.unwrap_or(0.0),
    };
    let m = &case.mesh;
    let mut core = CoreOptions::default();
    core.level.level = o.level.or(m.level);
    core.level.cell_size = o.cell_size.or(m.cell_size);
    core.level.min_feature_px = m.min_feature_px.unwrap_or(core.level.min_feature_px);
    core.level.max_cell_px = m.max_cell_px.unwrap_or(core.level.max_cell_px);
    core.refine.levels = o
        .refine_levels
        .or(m.refine_levels)
        .unwrap_or(core.refine.levels);
    core.refine.wall_cell_size = o.wall_cell_size.or(m.wall_cell_size);
    let sweeps = o.smoothing_iterations.or(m.smoothing_iterations);
    if let Some(n) = sweeps {
        core.smooth.iterations = n;
        core.smooth.refined_iterations = n;
    }
    core.smooth.feature_angle_deg = m.feature_angle.unwrap_or(core.smooth.feature_angle_deg);
    core.smooth.cleanup_layer = m.cleanup_layer.unwrap_or(core.smooth.cleanup_layer);
    core.smooth.spread_chamfers = m.spread_chamfers.unwrap_or(core.smooth.spread_chamfers);
    core.retry_below_quality = m.retry_below_quality.unwrap_or(core.retry_below_quality);
    core.finer_on_failed_checks = !o.keep_start_cell
        && m.finer_on_failed_checks
            .unwrap_or(core.finer_on_failed_checks);
    core.max_cells = o.max_cells.or(m.max_cells).unwrap_or(core.max_cells);
    check_core(&core)?;
    let p = case.patches;
    let d = PatchOptions::default();
    let patches = PatchOptions {
        left: p.left.unwrap_or(d.left),
        right: p.right.unwrap_or(d.right),
        bottom: p.bottom.unwrap_or(d.bottom),
        top: p.top.unwrap_or(d.top),
        wall: p.wall.unwrap_or(d.wall),
        walls_per_object: p.walls_per_object.unwrap_or(d.walls_per_object),
        by_color: color_patches(p.by_color.as_deref().unwrap_or_default())?,
    };
    patches.check_names()?;
    let mut output = output_options(&case.output, &o)?;
    if o.openfoam_case || case.output.openfoam_case.unwrap_or(false) {
        if !output.foam {
            return Err(ArchmeshError::Option {
                key: "openfoam-case".into(),
                why: "needs the foam format; add foam to --formats".into(),
            });
        }
        output.foam_case = Some(crate::foam_setup::case_setup(
            case.openfoam.as_ref(),
            case.boundary_layer.as_ref(),
        )?);
    }
    let (mut layers, yplus) = layer_options(case.boundary_layer.as_ref(), &o)?;
    let frame_walls = o.frame_wall_layers
        || case
            .boundary_layer
            .as_ref()
            .and_then(|t| t.frame_walls)
            .unwrap_or(false);
    if frame_walls {
        layers.frame_walls = frame_wall_bits(&layers, &patches)?;
        core.refine.frame_walls = layers.frame_walls;
    }
    if sweeps.is_none() && !layers.paper_steps.is_empty() {
        // The paper's layer mode keeps the core its Table 1 bounds were
        // checked on: its worst cells swing with the smallest change of the
        // core, and 6 sweeps after refinement instead of 10 moved the
        // Reichstag's max skew from 149.8° to 156.4°, past the paper's 150°.
        core.smooth.refined_iterations = core.smooth.iterations;
    }
    if let Some(first) = layers
        .first_height
        .filter(|_| layers.paper_steps.is_empty())
    {
        let heights = crate::layers::layer_heights(first, layers.growth, layers.layers);
        // The first core cell is the clean-up layer, `cleanup_fraction` of
        // the wall cell high; the stack may take `LAYER_SHARE` of it.
        let room = 1.0 / (LAYER_SHARE * core.smooth.cleanup_fraction.max(0.05));
        core.refine.min_wall_cell = heights.last().map(|t| room * t);
    }
    let extension = if o.no_extend || !(o.extend || case.extension.is_some()) {
        None
    } else {
        Some(ExtendOptions {
            max_cells: core.max_cells,
            ..extension_options(case.extension.as_ref())?
        })
    };
    Ok(RunSettings {
        extension,
        layers,
        yplus,
        image,
        title: case
            .title
            .unwrap_or_else(|| stem.to_string_lossy().into_owned()),
        field,
        core,
        patches,
        output,
        out_dir: o.out_dir.unwrap_or_else(|| PathBuf::from("out").join(stem)),
    })
}

fn check_core(core: &CoreOptions) -> Result<(), ArchmeshError> {
    let bad = |key: &str, why: String| {
        Err(ArchmeshError::Option {
            key: key.into(),
            why,
        })
    };
    if core.refine.levels > crate::refine::MAX_LEVELS {
        return bad(
            "refine_levels",
            format!(
                "{} is more than the {} allowed (each level triples the wall resolution)",
                core.refine.levels,
                crate::refine::MAX_LEVELS
            ),
        );
    }
    if let Some(w) = core.refine.wall_cell_size {
        if !(w.is_finite() && w > 0.0) {
            return bad(
                "wall_cell_size",
                format!("{} must be a finite length > 0 in metres", shown(w)),
            );
        }
    }
    if core.smooth.iterations > 1000 {
        return bad(
            "smoothing_iterations",
            format!("{} is too many; use at most 1000", core.smooth.iterations),
        );
    }
    if !(core.retry_below_quality.is_finite() && (0.0..=1.0).contains(&core.retry_below_quality)) {
        return bad(
            "retry_below_quality",
            format!(
                "{} must be a scaled Jacobian between 0 and 1 (0 keeps the first valid mesh)",
                core.retry_below_quality
            ),
        );
    }
    if !(core.smooth.feature_angle_deg.is_finite()
        && (0.0..=180.0).contains(&core.smooth.feature_angle_deg))
    {
        return bad(
            "feature_angle",
            format!(
                "{} must be an angle in degrees between 0 and 180",
                core.smooth.feature_angle_deg
            ),
        );
    }
    Ok(())
}

fn output_options(
    t: &crate::case::OutputTable,
    o: &Overrides,
) -> Result<OutputOptions, ArchmeshError> {
    let mut out = OutputOptions {
        fluent_binary: o.fluent_binary || t.fluent_binary.unwrap_or(false),
        foam_format: o.foam_format.or(t.foam_format).unwrap_or_default(),
        extrusion: t.extrusion,
        require_solver_checks: o.require_solver_checks || t.require_solver_checks.unwrap_or(false),
        ..Default::default()
    };
    if let Some(formats) = o.formats.clone().or_else(|| t.formats.clone()) {
        if formats.is_empty() {
            return Err(ArchmeshError::Option {
                key: "formats".into(),
                why: "is empty, so no mesh would be written; give at least one of msh, foam, vtu, vtk".into(),
            });
        }
        out.msh = false;
        out.foam = false;
        out.vtu = false;
        for f in formats {
            match f.trim() {
                "msh" => out.msh = true,
                "foam" => out.foam = true,
                "vtu" => out.vtu = true,
                "vtk" => out.legacy_vtk = true,
                other => {
                    return Err(ArchmeshError::Option {
                        key: "formats".into(),
                        why: format!("`{other}` is not a format; use msh, foam, vtu or vtk"),
                    })
                }
            }
        }
    }
    refuse_unused_foam_settings(t, o, out.foam)?;
    if let Some(dz) = out.extrusion {
        if !(dz.is_finite() && dz > 0.0 && dz <= MAX_EXTRUSION) {
            return Err(ArchmeshError::Option {
                key: "output.extrusion".into(),
                why: format!(
                    "{} must be a thickness > 0 and at most {MAX_EXTRUSION:e} m, in metres",
                    shown(dz)
                ),
            });
        }
    }
    Ok(out)
}

/// The polyMesh's encoding and extrusion go unused without the foam
/// format: refused when given beside the formats that leave it out (the
/// flag, or the case file's own `formats`). A case file's settings stand
/// aside for a `--formats` that leaves foam out, as for a quick look.
fn refuse_unused_foam_settings(
    t: &crate::case::OutputTable,
    o: &Overrides,
    foam: bool,
) -> Result<(), ArchmeshError> {
    if foam {
        return Ok(());
    }
    let same_source = o.formats.is_none();
    refuse_first_given(
        &[
            ("foam-format", o.foam_format.is_some()),
            ("output.foam_format", same_source && t.foam_format.is_some()),
            ("output.extrusion", same_source && t.extrusion.is_some()),
        ],
        "is for the OpenFOAM polyMesh, which the formats leave out; add foam to the formats or leave it out",
    )
}

/// Refuses the first of `keys` that is given (true), with `why`: for
/// values that would go unused.
fn refuse_first_given(keys: &[(&str, bool)], why: &str) -> Result<(), ArchmeshError> {
    match keys.iter().find(|&&(_, given)| given) {
        Some(&(key, _)) => Err(ArchmeshError::Option {
            key: key.into(),
            why: why.into(),
        }),
        None => Ok(()),
    }
}

/// The thickest one-cell slab: past it the cells' volumes near overflow.
const MAX_EXTRUSION: f64 = 1e6;

/// Share of the first core cell the boundary-layer stack is planned to take.
const LAYER_SHARE: f64 = 0.8;

/// The layer options and, when the first height comes from a y+ target,
/// the sizing behind it.
fn layer_options(
    t: Option<&crate::case::LayerTable>,
    o: &Overrides,
) -> Result<(LayerOptions, Option<YplusResult>), ArchmeshError> {
    let d = LayerOptions::default();
    let empty = crate::case::LayerTable::default();
    let t = t.unwrap_or(&empty);
    let mut opts = LayerOptions {
        layers: o.layers.or(t.layers).unwrap_or(d.layers),
        growth: o.growth.or(t.growth).unwrap_or(d.growth),
        ..d
    };
    let mut sizing = None;
    opts.first_height = match (o.first_height.or(t.first_height), o.yplus.or(t.yplus)) {
        (Some(h), _) => Some(h),
        (None, Some(yplus)) => {
            let r =
                size_first_cell(&yplus_input(t, yplus)?).map_err(|e| ArchmeshError::Option {
                    key: "boundary_layer".into(),
                    why: e.to_string(),
                })?;
            let h = r.first_cell_height;
            sizing = Some(r);
            Some(h)
        }
        (None, None) => None,
    };
    opts.paper_steps = match (&o.paper_steps, &t.paper_steps) {
        (Some(given), _) => given.clone(),
        (None, Some(table)) => table
            .iter()
            .map(|&(steps, step_size)| PaperStep { steps, step_size })
            .collect(),
        (None, None) => Vec::new(),
    };
    if !opts.paper_steps.is_empty() {
        crate::paper_layers::check(&opts.paper_steps)?;
        refuse_direct_mode_values(t, o, opts.paper_steps.len() as u32)?;
        opts.layers = opts.paper_steps.len() as u32;
        return Ok((opts, sizing));
    }
    if opts.first_height.is_some() || o.layers.is_some() || o.growth.is_some() {
        crate::layers::check(&opts)?;
    }
    // A layer flag with no layers to shape would be dropped without a word.
    if opts.first_height.is_none() {
        refuse_first_given(
            &[
                ("layers", o.layers.is_some()),
                ("growth", o.growth.is_some()),
            ],
            "needs a first-layer height: give --first-height or a [boundary_layer] table",
        )?;
    }
    Ok((opts, sizing))
}

/// In the paper's mode the steps set the layers and their thickness: a
/// layer count that differs from the steps', or a growth ratio, given
/// beside them would go unused. `--paper-steps` replaces the case's layer
/// mode, so the case table's `layers` and `growth` stand aside for it (the
/// validation runs the paper's mode on the cases so); beside the table's
/// own `paper_steps` they are refused, as the flags are.
fn refuse_direct_mode_values(
    t: &crate::case::LayerTable,
    o: &Overrides,
    n: u32,
) -> Result<(), ArchmeshError> {
    let from_table = o.paper_steps.is_none();
    let layers = o.layers.or(t.layers.filter(|_| from_table));
    if let Some(asked) = layers.filter(|&k| k != n) {
        return Err(ArchmeshError::Option {
            key: "boundary_layer.layers".into(),
            why: format!(
                "{asked} layers, but paper_steps gives {n}; leave layers out in the paper mode"
            ),
        });
    }
    refuse_first_given(
        &[
            ("growth", o.growth.is_some()),
            ("boundary_layer.growth", from_table && t.growth.is_some()),
        ],
        "is for the direct mode; in the paper's mode (paper_steps) each layer's smoothing steps set its thickness: leave growth out",
    )
}

/// The `Side` bits of the frame sides whose patch is a wall, for
/// `boundary_layer.frame_walls`; an error if there are none or if the
/// layers cannot take them.
fn frame_wall_bits(layers: &LayerOptions, patches: &PatchOptions) -> Result<u8, ArchmeshError> {
    let bad = |why: &str| {
        Err(ArchmeshError::Option {
            key: "boundary_layer.frame_walls".into(),
            why: why.into(),
        })
    };
    if layers.first_height.is_none() {
        return bad("needs boundary layers: give a first height or a y+ target");
    }
    if !layers.paper_steps.is_empty() {
        return bad(
            "is for the direct mode; the paper's mode (paper_steps) layers the solids only",
        );
    }
    let sides = patches.wall_sides();
    if sides.is_empty() {
        return bad("no frame side's patch is a wall; give the ground side the type wall");
    }
    Ok(sides.iter().fold(0, |bits, s| bits | s.bit()))
}

fn yplus_input(t: &crate::case::LayerTable, yplus: f64) -> Result<YplusInput, ArchmeshError> {
    let need = |key: &str, v: Option<f64>| {
        v.ok_or_else(|| ArchmeshError::Option {
            key: format!("boundary_layer.{key}"),
            why: "is required with boundary_layer.yplus (a case file's [boundary_layer]: --yplus on an image has no flow to size for; give --first-height)".into(),
        })
    };
    let fluid = match (t.density, t.viscosity, t.fluid.as_deref()) {
        (Some(_), Some(_), None) if t.temperature.is_some() => {
            return Err(ArchmeshError::Option {
                key: "boundary_layer.temperature".into(),
                why: "is for fluid = \"air\"; with density and viscosity it would not be used, so leave it out".into(),
            })
        }
        (Some(density), Some(viscosity), None) => Fluid::Given { density, viscosity },
        (None, None, Some("air")) => Fluid::air(need("temperature", t.temperature)?),
        _ => {
            return Err(ArchmeshError::Option {
                key: "boundary_layer.fluid".into(),
                why: "give density and viscosity, or fluid = \"air\" with temperature, in the case file's [boundary_layer] (on an image, give --first-height instead of --yplus)".into(),
            })
        }
    };
    let correlation: Correlation = match &t.correlation {
        Some(c) => c.parse().map_err(|e| ArchmeshError::Option {
            key: "boundary_layer.correlation".into(),
            why: format!("{e}"),
        })?,
        None => Correlation::default(),
    };
    Ok(YplusInput {
        velocity: need("velocity", t.velocity)?,
        length: need("length", t.length)?,
        yplus,
        fluid,
        correlation,
    })
}

/// `[extension]` over the defaults (5H, 15H, 5H above, ground not extended).
fn extension_options(t: Option<&ExtensionTable>) -> Result<ExtendOptions, ArchmeshError> {
    let d = ExtendOptions::default();
    let Some(t) = t else { return Ok(d) };
    let extent = |key: &str, v: &Option<ExtentValue>, default: Extent| match v {
        None => Ok(default),
        Some(v) => parse_extent(key, v),
    };
    Ok(ExtendOptions {
        upstream: extent("upstream", &t.upstream, d.upstream)?,
        downstream: extent("downstream", &t.downstream, d.downstream)?,
        above: extent("above", &t.above, d.above)?,
        below: extent("below", &t.below, d.below)?,
        max_ratio: t.max_ratio.unwrap_or(d.max_ratio),
        ..d
    })
}

/// 12.5 → 12.5 m; "5H" → 5 building heights; 0 → not extended.
fn parse_extent(key: &str, v: &ExtentValue) -> Result<Extent, ArchmeshError> {
    let bad = || ArchmeshError::Option {
        key: format!("extension.{key}"),
        why: "give metres (e.g. 200.0) or building heights (e.g. \"5H\"), ≥ 0".into(),
    };
    let e = match v {
        ExtentValue::Metres(m) => Extent::Metres(*m),
        ExtentValue::Text(s) => {
            let k = s.trim().strip_suffix(['H', 'h']).ok_or_else(bad)?;
            Extent::Heights(k.trim().parse::<f64>().map_err(|_| bad())?)
        }
    };
    match e {
        Extent::Metres(v) | Extent::Heights(v) if !(v.is_finite() && v >= 0.0) => Err(bad()),
        Extent::Metres(v) | Extent::Heights(v) if v == 0.0 => Ok(Extent::None),
        e => Ok(e),
    }
}

/// The colour-coded patches, checked (errors name the entry).
fn color_patches(
    t: &[crate::case::ColorPatchTable],
) -> Result<Vec<crate::patch_colors::ColorPatch>, ArchmeshError> {
    use crate::patch_colors::{ColorPatch, DEFAULT_TOLERANCE, MAX_COLOR_PATCHES};
    if t.len() > MAX_COLOR_PATCHES {
        return Err(ArchmeshError::Option {
            key: "patches.by_color".into(),
            why: format!("{} entries; at most {MAX_COLOR_PATCHES}", t.len()),
        });
    }
    t.iter()
        .enumerate()
        .map(|(k, c)| {
            let tolerance = c.tolerance.unwrap_or(DEFAULT_TOLERANCE);
            if !(tolerance.is_finite() && (0.0..=442.0).contains(&tolerance)) {
                return Err(ArchmeshError::Option {
                    key: format!("patches.by_color[{k}].tolerance"),
                    why: format!(
                        "{} must be an RGB distance between 0 and 442",
                        shown(tolerance)
                    ),
                });
            }
            Ok(ColorPatch {
                color: c.color,
                tolerance,
                patch: crate::patches::PatchSpec {
                    name: c.name.clone(),
                    kind: c.kind,
                },
            })
        })
        .collect()
}
