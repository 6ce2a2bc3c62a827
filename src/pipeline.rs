//! Runs the stages in order, times them, checks the invariants and gathers
//! each stage's diagnostics. The library entry points take typed options
//! only; the CLI builds them.

use crate::contour::{dual_contour, ContourOptions, ContourResult};
use crate::field::{Field, FieldOptions};
use crate::level::{choose_level, GridSigns, LevelOptions, LevelResult};
use crate::mesh::QuadMesh;
use crate::refine::{level_plan, levels_for, refine, RefineOptions, RefineResult};
use crate::smooth::{smooth, untangle, SmoothOptions, SmoothResult};
use crate::topology::Topology;
use crate::ArchmeshError;
use glam::DVec2;
use std::time::Instant;

/// All options of the core mesher (stages 2–5; stage 1 is loaded separately).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CoreOptions {
    pub level: LevelOptions,
    pub contour: ContourOptions,
    pub refine: RefineOptions,
    pub smooth: SmoothOptions,
    /// Run `sanity_check` after every stage (tests do); the final mesh is
    /// always checked. Default false.
    pub check_every_stage: bool,
    /// Runs whose estimated cell count exceeds this are refused before
    /// meshing. Default 20 million.
    pub max_cells: u64,
    /// A grid's valid mesh whose worst scaled Jacobian is below this is
    /// built again in the grid's other variants (see `Variant`), and the
    /// best is kept: each variant repairs corners the others spoil, and
    /// the worst quad swings with them (a skyline on 3 m cells: 0.17 in the
    /// first variant, 0.32 in another; 0.42 once layered). 0 keeps the
    /// first valid mesh. Default 0.3: in 75 runs across both cases, the
    /// skyline and a domed block at many cell sizes, every variant that
    /// improved the worst quad started below 0.3, while the runs between
    /// 0.3 and 0.4 paid a second build for nothing (an 8.2M-quad skyline:
    /// 0.399 one way, invalid the other, 6 s).
    pub retry_below_quality: f64,
    /// A run whose mesh fails the solvers' own checks (checkMesh's face
    /// skewness above 4, say, at a cusp of the drawing that its starting
    /// cells are too coarse for) is built again from starting cells half the
    /// size, which usually mends it, and the finer mesh is written if it
    /// passes them; else the first is. Not below 1 px starting cells.
    /// Default true; false writes the first mesh with its warnings.
    pub finer_on_failed_checks: bool,
}

impl Default for CoreOptions {
    fn default() -> Self {
        CoreOptions {
            level: LevelOptions::default(),
            contour: ContourOptions::default(),
            refine: RefineOptions::default(),
            smooth: SmoothOptions::default(),
            check_every_stage: false,
            max_cells: crate::estimate::DEFAULT_MAX_CELLS,
            retry_below_quality: 0.3,
            finer_on_failed_checks: true,
        }
    }
}

/// Wall-clock time of one stage, and the process's peak memory when it ended.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StageTime {
    pub stage: &'static str,
    pub seconds: f64,
    /// The process's peak resident memory so far (its high-water mark, in
    /// bytes) at the end of the stage; None where the system does not say.
    /// The mark only rises: the stage at which it rose set the peak.
    pub peak_rss_bytes: Option<u64>,
}

impl StageTime {
    /// The stage that started at `start` and ends now.
    pub fn since(stage: &'static str, start: Instant) -> StageTime {
        StageTime::between(stage, start, Instant::now())
    }

    /// The stage that ran from `start` to `end` (its peak memory read now).
    pub fn between(stage: &'static str, start: Instant, end: Instant) -> StageTime {
        StageTime {
            stage,
            seconds: end.saturating_duration_since(start).as_secs_f64(),
            peak_rss_bytes: peak_resident_bytes(),
        }
    }
}

/// The process's peak resident memory so far, in bytes (getrusage's
/// `ru_maxrss`, which Linux gives in kilobytes).
#[cfg(target_os = "linux")]
fn peak_resident_bytes() -> Option<u64> {
    use nix::sys::resource::{getrusage, UsageWho};
    let usage = getrusage(UsageWho::RUSAGE_SELF).ok()?;
    u64::try_from(usage.max_rss()).ok().map(|kb| kb * 1024)
}

/// Not known off Linux (other systems give `ru_maxrss` in other units).
#[cfg(not(target_os = "linux"))]
fn peak_resident_bytes() -> Option<u64> {
    None
}

/// What the core stages report.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CoreReport {
    /// The starting cell size actually used, pixels (finer than
    /// `level.cell_px` after retries).
    pub start_cell_px: f64,
    /// Why the mesh was rebuilt from a finer grid, one line per retry.
    pub retries: Vec<String>,
    pub level: LevelResult,
    pub contour: ContourResult,
    pub refine: RefineResult,
    pub untangle: SmoothResult,
    pub smooth: SmoothResult,
    pub timings: Vec<StageTime>,
    pub warnings: Vec<String>,
}

/// Receives the name of each stage as it starts (for progress display),
/// and the moment the run's freed memory can go back to the system.
pub trait Progress {
    fn stage(&mut self, _name: &'static str) {}
    /// Called once, after the mesh has been handed to the writers' model
    /// and before the mesh files are written: the stages' work memory is freed,
    /// and the writers are about to allocate their own (the face list and
    /// its edge matching). The binary hands the allocator's free pages
    /// back to the system here (the library holds no unsafe code to do it).
    fn release_freed_memory(&mut self) {}
}
impl Progress for () {}

/// Stages 2–5 on a loaded field. The mesh comes back in metres.
pub fn mesh_field(
    field: Field,
    opts: &CoreOptions,
    progress: &mut dyn Progress,
) -> Result<(QuadMesh, Field, CoreReport), ArchmeshError> {
    let (core, field) = mesh_field_keeping_topology(field, opts, progress)?;
    Ok((core.mesh, field, core.report))
}

/// The core mesh with the maps of its quads (for the layers, which would
/// otherwise build them again) and its report.
pub struct Core {
    pub mesh: QuadMesh,
    pub topology: Topology,
    pub report: CoreReport,
}

/// [`mesh_field`], keeping the maps of the final quads.
pub fn mesh_field_keeping_topology(
    mut field: Field,
    opts: &CoreOptions,
    progress: &mut dyn Progress,
) -> Result<(Core, Field), ArchmeshError> {
    let mut timings = Vec::new();
    let mut timed = |stage: &'static str, t: Instant| timings.push(StageTime::since(stage, t));

    progress.stage("level");
    let t = Instant::now();
    let (level, level_grid) = choose_level(&mut field, &opts.level)?;
    timed("level", t);
    // The first grid tried is the level's: its signs are not sampled again.
    let mut known_grid = Some(level_grid);

    // A starting grid can keep the topology and still be too coarse for a
    // valid mesh (a fluid wedge narrower than a cell, spikes at a near
    // pinch): the mesh is then rebuilt from grids twice, four and eight
    // times as fine. A wall corner that falls exactly on the grid's
    // vertices can defeat every finer grid too (a 10 px block on a 2 px
    // grid); then grids twice and four times as coarse are tried, as long
    // as they keep the topology. Each retry is reported.
    let mut attempts = GridAttempts::new(&field, &level);
    let mut retries = Vec::new();
    let mut cell_px = level.cell_px;
    // Each grid is tried in up to four variants (see `Variant`), in order,
    // until one gives a valid mesh whose worst quad reaches
    // `retry_below_quality`; if none reaches it, the best valid one is
    // kept, and if none is valid, the next grid is tried.
    let built = loop {
        let grid = match known_grid.take() {
            Some(grid) => grid,
            None => {
                let t = Instant::now();
                let grid = GridSigns::new(&field, cell_px);
                timed("contour", t);
                grid
            }
        };
        match best_variant(&field, &grid, opts, progress, &mut timed, &mut retries)? {
            Some(built) => break built,
            None => {
                let Some(next) = attempts.next() else {
                    return Err(no_valid_grid(&retries, cell_px));
                };
                retries.push(format!(
                    "no variant of the {cell_px} px starting grid gave a valid mesh; rebuilt from a {next} px grid"
                ));
                cell_px = next;
            }
        }
    };
    let Built {
        mesh,
        topology,
        contour,
        untangle: untangle_res,
        refine: refine_res,
        smooth: smooth_res,
        worst: _,
    } = built;

    let mut warnings = level.warnings.clone();
    warnings.extend(retries.iter().cloned());
    warnings.extend(contour.warnings.iter().cloned());
    warnings.extend(level_plan(&opts.refine, cell_px * field.pixel_size).warning());
    let report = CoreReport {
        start_cell_px: cell_px,
        retries,
        level,
        contour,
        refine: refine_res,
        untangle: untangle_res,
        smooth: smooth_res,
        timings,
        warnings,
    };
    Ok((
        Core {
            mesh,
            topology,
            report,
        },
        field,
    ))
}

/// Grids this fine (pixels) or finer are first tried with the clean-up
/// layer kept whole at convex corners.
const KEEP_CORNER_ROOM_FIRST_PX: f64 = 3.0;
/// Rebuilds from a grid half as fine at most this many times.
const MAX_RETRIES: usize = 3;
/// No retry below this starting cell size (pixels).
const MIN_RETRY_CELL_PX: f64 = 0.5;
/// Coarser retries at most this many times.
const MAX_COARSER: usize = 2;
/// A coarser retry keeps at least this many cells across the smaller side.
const MIN_CELLS_ACROSS: f64 = 8.0;

/// The starting cell sizes to retry with, in order, after the chosen one
/// failed: up to `MAX_RETRIES` halvings (not below `MIN_RETRY_CELL_PX`),
/// then up to `MAX_COARSER` doublings that keep the topology and
/// `MIN_CELLS_ACROSS`. The coarser ones are checked only when reached: the
/// topology check samples the whole field.
struct GridAttempts<'f> {
    field: &'f Field,
    level: &'f crate::level::LevelResult,
    finer: f64,
    finer_left: usize,
    coarser: f64,
    coarser_left: usize,
}

impl<'f> GridAttempts<'f> {
    fn new(field: &'f Field, level: &'f crate::level::LevelResult) -> Self {
        GridAttempts {
            field,
            level,
            finer: level.cell_px,
            finer_left: MAX_RETRIES,
            coarser: level.cell_px,
            coarser_left: MAX_COARSER,
        }
    }
}

impl Iterator for GridAttempts<'_> {
    type Item = f64;
    fn next(&mut self) -> Option<f64> {
        if self.finer_left > 0 && self.finer > MIN_RETRY_CELL_PX {
            self.finer_left -= 1;
            self.finer /= 2.0;
            return Some(self.finer);
        }
        if self.coarser_left == 0 || !self.level.topology_preserved {
            return None;
        }
        let c = self.coarser * 2.0;
        let across = self.field.width.min(self.field.height) as f64;
        let keeps = across / c >= MIN_CELLS_ACROSS
            && crate::level::grid_keeps_topology(
                self.field,
                c,
                self.level.fluid_components,
                self.level.solid_components,
            );
        if !keeps {
            self.coarser_left = 0;
            return None;
        }
        self.coarser_left -= 1;
        self.coarser = c;
        Some(c)
    }
}

/// One way to build a grid's mesh: whether the clean-up layer is kept
/// whole at convex corners (`SmoothOptions::cleanup_keeps_corner_room`),
/// and whether chamfered corners are spread (`SmoothOptions::spread_chamfers`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Variant {
    keep_corner_room: bool,
    spread_chamfers: bool,
}

impl Variant {
    fn describe(self) -> String {
        format!(
            "the clean-up layer {} at convex corners, chamfers {}",
            if self.keep_corner_room {
                "kept whole"
            } else {
                "not kept whole"
            },
            if self.spread_chamfers {
                "spread"
            } else {
                "left"
            }
        )
    }
}

/// The variants of a grid in the order they are tried. Grids of 3 px and
/// finer start with the clean-up layer kept whole, because there the other
/// way fails at pixel-aligned convex corners on grid vertices (seen at 1,
/// 2 and 2.4 px; 4 px grids work). Spreading chamfers comes first: it
/// lifts the worst quad where a cut corner pinches the refined band (the
/// Reichstag drawn at 0.05 m per pixel, on 1.2 m cells: 0.30 left, 0.59
/// spread), but at some pixel-aligned corners it leaves an invalid or
/// poorer mesh that the grid without it does not.
fn variants(cell_px: f64, opts: &CoreOptions) -> Vec<Variant> {
    let first = cell_px <= KEEP_CORNER_ROOM_FIRST_PX;
    let spread: &[bool] = if opts.smooth.spread_chamfers {
        &[true, false]
    } else {
        &[false]
    };
    spread
        .iter()
        .flat_map(|&spread_chamfers| {
            [first, !first].map(|keep_corner_room| Variant {
                keep_corner_room,
                spread_chamfers,
            })
        })
        .collect()
}

/// Builds a grid's variants in order (see `variants`) and returns the
/// first valid mesh whose worst quad reaches `opts.retry_below_quality`,
/// else the best valid one (the earlier of equals), else None. A variant
/// that cannot improve on one already built is skipped (see
/// `cannot_help`). Every variant that is not kept is reported in
/// `retries`.
fn best_variant(
    field: &Field,
    grid: &GridSigns,
    opts: &CoreOptions,
    progress: &mut dyn Progress,
    timed: &mut dyn FnMut(&'static str, Instant),
    retries: &mut Vec<String>,
) -> Result<Option<Built>, ArchmeshError> {
    let cell_px = grid.h;
    // The variants differ in their smoothing only: one estimate serves all.
    refuse_oversized(field, grid, opts)?;
    let mut best: Option<(f64, Variant, Built)> = None;
    let mut built: Vec<BuiltVariant> = Vec::new();
    for variant in variants(cell_px, opts) {
        if cannot_help(variant, &built, cell_px) {
            continue;
        }
        let mut o = opts.clone();
        o.smooth.cleanup_keeps_corner_room = variant.keep_corner_room;
        o.smooth.spread_chamfers = variant.spread_chamfers;
        let mut untangled = None;
        let mut worst_at = None;
        match build(field, grid, &o, progress, timed, &mut untangled) {
            Err(ArchmeshError::Defect { stage, defect }) => retries.push(format!(
                "the {cell_px} px starting grid, {}: invalid mesh after `{stage}` ({defect})",
                variant.describe()
            )),
            Err(e) => return Err(e),
            Ok(mesh) => {
                let (worst, at) = mesh.worst;
                worst_at = Some(at / field.pixel_size);
                if worst >= opts.retry_below_quality {
                    if let Some((w, v, _)) = &best {
                        retries.push(kept_note(cell_px, *v, *w, variant, worst));
                    }
                    return Ok(Some(mesh));
                }
                retries.push(format!(
                    "the {cell_px} px starting grid, {}: worst scaled Jacobian {worst:.3}, below {}",
                    variant.describe(),
                    opts.retry_below_quality
                ));
                if best.as_ref().is_none_or(|(w, _, _)| worst > *w) {
                    best = Some((worst, variant, mesh));
                }
            }
        }
        if let Some(untangle) = untangled {
            built.push(BuiltVariant {
                variant,
                untangle,
                worst_at,
            });
        }
    }
    Ok(best.map(|(worst, variant, built)| {
        retries.push(format!(
            "kept the {cell_px} px starting grid's mesh with {} (worst scaled Jacobian {worst:.3})",
            variant.describe()
        ));
        built
    }))
}

/// True if `variant` cannot improve on a variant already built: it would
/// build the same mesh (no chamfers to spread or leave; no quads inverted
/// at convex corners to keep the layer whole over), or it differs from the
/// built one only near sites farther than `VARIANT_REACH` starting cells
/// from that one's worst quad, which it would then keep.
fn cannot_help(variant: Variant, built: &[BuiltVariant], cell_px: f64) -> bool {
    let far = |worst_at: Option<DVec2>, sites: &[DVec2]| {
        worst_at.is_some_and(|p| far_from_sites(p, sites, cell_px))
    };
    built.iter().any(|b| {
        let u = &b.untangle;
        let same_spread = b.variant.spread_chamfers == variant.spread_chamfers
            || u.spread.chamfer_sites.is_empty()
            || far(b.worst_at, &u.spread.chamfer_sites);
        // The corner quads were found with the built variant's spreading;
        // where spreading is irrelevant here, so is that difference.
        let same_keep = b.variant.keep_corner_room == variant.keep_corner_room
            || u.corner_sites.is_empty()
            || far(b.worst_at, &u.corner_sites);
        same_spread && same_keep
    })
}

/// True if `p` lies farther than `VARIANT_REACH` starting cells of
/// `cell_px` from every site (all in pixels).
pub fn far_from_sites(p: DVec2, sites: &[DVec2], cell_px: f64) -> bool {
    let reach = VARIANT_REACH * cell_px;
    sites.iter().all(|s| s.distance(p) > reach)
}

/// Variants differ only this many starting cells around their sites.
const VARIANT_REACH: f64 = 3.0;

/// A variant built on a grid: its untangling report and, if its mesh was
/// valid, where its worst quad is (pixels).
struct BuiltVariant {
    variant: Variant,
    untangle: SmoothResult,
    worst_at: Option<DVec2>,
}

/// The smallest corner sine over all quads (Verdict's quad scaled
/// Jacobian) and the centre of the first quad that has it.
pub fn worst_quad(mesh: &QuadMesh) -> (f64, DVec2) {
    use rayon::prelude::*;
    let (worst, q) = (0..mesh.quads.len())
        .into_par_iter()
        .map(|q| (crate::smooth::min_corner_sine(mesh.corners(q)), q))
        .reduce(
            || (f64::INFINITY, usize::MAX),
            |a, b| {
                if b.0 < a.0 || (b.0 == a.0 && b.1 < a.1) {
                    b
                } else {
                    a
                }
            },
        );
    let centre = if q == usize::MAX {
        DVec2::ZERO
    } else {
        mesh.corners(q).iter().sum::<DVec2>() / 4.0
    };
    (worst, centre)
}

fn kept_note(cell_px: f64, poor: Variant, poor_worst: f64, kept: Variant, worst: f64) -> String {
    format!(
        "kept the {cell_px} px starting grid's mesh with {} (worst scaled Jacobian {worst:.3}, against {poor_worst:.3} with {})",
        kept.describe(),
        poor.describe()
    )
}

/// The error of a run whose every grid failed, with the last defect reported.
fn no_valid_grid(retries: &[String], cell_px: f64) -> ArchmeshError {
    ArchmeshError::Geometry(format!(
        "no starting grid gave a valid mesh (the last tried was {cell_px} px: {}); set another cell_size or level, or smooth the drawing",
        retries.last().map(String::as_str).unwrap_or("no attempt")
    ))
}

/// The mesh of stages 3–5 and their diagnostics.
struct Built {
    mesh: QuadMesh,
    topology: Topology,
    contour: ContourResult,
    untangle: SmoothResult,
    refine: RefineResult,
    smooth: SmoothResult,
    /// The mesh's worst quad by corner sine and its centre (metres), for
    /// choosing among the variants.
    worst: (f64, DVec2),
}

/// Stages 3–5 from a starting grid; the mesh comes back in metres.
fn build(
    field: &Field,
    grid: &GridSigns,
    opts: &CoreOptions,
    progress: &mut dyn Progress,
    timed: &mut dyn FnMut(&'static str, Instant),
    untangled: &mut Option<SmoothResult>,
) -> Result<Built, ArchmeshError> {
    let cell_px = grid.h;
    progress.stage("contour");
    let t = Instant::now();
    // The contouring edits its copy of the signs (pinches, detached regions).
    let (mesh, contour) = dual_contour(field, grid.clone(), &opts.contour);
    timed("contour", t);
    check(opts, "contour", &mesh)?;

    progress.stage("untangle");
    let t = Instant::now();
    let (mesh, untangle_res, untangled_topo) = untangle(mesh, field, &opts.smooth);
    timed("untangle", t);
    *untangled = Some(untangle_res.clone());
    if mesh.quads.is_empty() {
        // At one pixel there is no smaller cell to suggest.
        let fix = if cell_px > 1.0 {
            "set a smaller cell_size or level"
        } else {
            "the fluid is under a pixel wide everywhere: draw it at a higher resolution, or smooth it (smoothing_sigma)"
        };
        return Err(ArchmeshError::Geometry(format!(
            "the fluid region is thinner than one {cell_px} px starting cell everywhere, so no quad can be made; {fix}"
        )));
    }
    check(opts, "untangle", &mesh)?;

    progress.stage("refine");
    let t = Instant::now();
    let levels = levels_for(&opts.refine, cell_px * field.pixel_size);
    // Without refinement the quads stay the untangled ones: keep their
    // maps for the smoothing (and drop them before a refinement).
    let known = (levels == 0).then_some(untangled_topo);
    let (mesh, refine_res) = refine(mesh, levels, opts.refine.frame_walls);
    timed("refine", t);
    check(opts, "refine", &mesh)?;

    progress.stage("smooth");
    let t = Instant::now();
    let (mut mesh, smooth_res, topo) = smooth(mesh, field, &opts.smooth, known);
    to_metres(&mut mesh, field.pixel_size);
    // The check and the worst quad are part of the stage's time.
    let checked = mesh.sanity_check_with(&topo);
    let worst = worst_quad(&mesh);
    timed("smooth", t);
    checked.map_err(|defect| ArchmeshError::Defect {
        stage: "smooth",
        defect,
    })?;
    Ok(Built {
        worst,
        mesh,
        topology: topo,
        contour,
        untangle: untangle_res,
        refine: refine_res,
        smooth: smooth_res,
    })
}

/// Refuses a run whose estimated cell count exceeds `max_cells`.
fn refuse_oversized(
    field: &Field,
    grid: &GridSigns,
    opts: &CoreOptions,
) -> Result<(), ArchmeshError> {
    let cell_px = grid.h;
    let levels = levels_for(&opts.refine, cell_px * field.pixel_size);
    let estimate = crate::estimate::estimate_cells(grid, levels, opts.refine.frame_walls);
    if estimate <= opts.max_cells {
        return Ok(());
    }
    Err(ArchmeshError::Option {
        key: "max_cells".into(),
        why: format!(
            "the mesh would have about {estimate} cells ({cell_px} px starting cells, {levels} refinement levels), more than {}; coarsen it (a larger --cell-size, fewer --refine-levels, a larger --wall-cell-size) or raise --max-cells",
            opts.max_cells
        ),
    })
}

fn check(opts: &CoreOptions, stage: &'static str, mesh: &QuadMesh) -> Result<(), ArchmeshError> {
    if opts.check_every_stage {
        mesh.sanity_check_topology()
            .map_err(|defect| ArchmeshError::Defect { stage, defect })?;
    }
    Ok(())
}

/// Pixel units (y up) → metres.
pub fn to_metres(mesh: &mut QuadMesh, pixel_size: f64) {
    for p in &mut mesh.points {
        *p *= pixel_size;
    }
}

/// Stage 1 plus the core, from an image file. The field goes once the
/// core is built (no later stage reads it; a rebuild derives it again from
/// the image, see `run.rs`); the decoded image is handed back.
pub fn mesh_image(
    path: &std::path::Path,
    field_opts: &FieldOptions,
    opts: &CoreOptions,
    progress: &mut dyn Progress,
) -> Result<(Core, image::DynamicImage), ArchmeshError> {
    progress.stage("field");
    let t = Instant::now();
    let (field, img) = crate::field::load_field(path, field_opts)?;
    let field_time = StageTime::since("field", t);
    let (mut core, _) = mesh_field_keeping_topology(field, opts, progress)?;
    core.report.timings.insert(0, field_time);
    Ok((core, img))
}
