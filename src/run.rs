//! One `archmesh mesh` run from typed settings to files on disk.

use crate::layers::Layered;
use crate::mesh::QuadMesh;
use crate::output::{stage_mesh_files, to_model, Staged};
use crate::pipeline::{mesh_image, Core, CoreReport, Progress, StageTime};
use crate::quality::{mesh_quality_with, QualityOptions, QualityReport};
use crate::settings::RunSettings;
use crate::topology::{BoundaryRing, PointQuads, Topology};
use crate::ArchmeshError;
use archmesh_writers::CellField;
use std::path::PathBuf;
use std::time::Instant;

/// What `report.json` holds.
#[derive(Debug, serde::Serialize)]
pub struct RunReport {
    pub archmesh_version: &'static str,
    pub title: String,
    pub image: String,
    pub pixel_size: f64,
    pub cells: usize,
    pub points: usize,
    pub boundary_edges: usize,
    pub area: f64,
    pub bounds: [f64; 4],
    pub patches: Vec<PatchCount>,
    #[serde(flatten)]
    pub quality: QualityReport,
    pub stages: CoreReport,
    pub timings: Vec<StageTime>,
    pub warnings: Vec<String>,
    /// The ten worst cells by the paper's scaled Jacobian, to find them in ParaView.
    pub worst_cells: Vec<WorstCell>,
    /// Paper Table 2 for the layer cells, first-layer heights and y+.
    pub boundary_layer: Option<crate::layers::LayerReport>,
    /// The y+ sizing behind the first-layer height, if any.
    pub yplus_sizing: Option<crate::yplus::YplusResult>,
    /// The extension to the ambient domain, if any.
    pub extension: Option<crate::extend::ExtendReport>,
    /// What OpenFOAM's `checkMesh` and Fluent's orthogonal quality will say
    /// of the written mesh (see `solver_checks`).
    pub solver_checks: Option<crate::solver_checks::SolverChecks>,
    /// Each mesh file's size and writer time (the preview, staged before
    /// them, and report.json, after, are not in it).
    pub writes: Vec<crate::output::FileWrite>,
}

#[derive(Debug, serde::Serialize)]
pub struct WorstCell {
    pub cell: usize,
    pub scaled_jacobian: f64,
    /// Centre, metres.
    pub x: f64,
    pub y: f64,
}

#[derive(Debug, serde::Serialize)]
pub struct PatchCount {
    pub name: String,
    #[serde(rename = "type")]
    pub kind: archmesh_writers::PatchKind,
    pub faces: usize,
}

/// The result of a run: where the files went and the report.
pub struct RunOutcome {
    pub files: Vec<PathBuf>,
    pub report: RunReport,
}

/// A layered mesh's per-cell layer numbers, first-layer quads and result.
type LayerParts = (Vec<u32>, Vec<(u32, [u32; 2])>, crate::layers::LayerResult);

/// The drawn mesh (the core, with its boundary layers if any) before the
/// preview and the extension.
struct Drawn {
    core: CoreReport,
    mesh: QuadMesh,
    /// The maps of `mesh`, when a stage before built them.
    maps: Option<Topology>,
    layers: Option<LayerParts>,
    timings: Vec<StageTime>,
}

/// Adds the boundary layers (if the settings ask for them) to a core mesh.
fn with_layers(
    s: &RunSettings,
    core: Core,
    progress: &mut dyn Progress,
) -> Result<Drawn, ArchmeshError> {
    let Core {
        mesh: core_mesh,
        topology: core_topology,
        report: core,
    } = core;
    let mut timings = core.timings.clone();
    // Each mesh copy is dropped as soon as the next stage's exists: the
    // peak memory is the largest two copies, not all of them.
    let paper = !s.layers.paper_steps.is_empty();
    if !paper && s.layers.first_height.is_none() {
        return Ok(Drawn {
            core,
            mesh: core_mesh,
            maps: Some(core_topology),
            layers: None,
            timings,
        });
    }
    let layers = if paper {
        s.layers.paper_steps.len() as u32
    } else {
        s.layers.layers
    };
    let frame_walls = if paper { 0 } else { s.layers.frame_walls };
    crate::layers::refuse_too_many_cells(
        &core_mesh,
        &core_topology.ring,
        layers,
        frame_walls,
        s.core.max_cells,
    )?;
    progress.stage("layers");
    let t = Instant::now();
    let Layered {
        mesh,
        layer,
        first_layer,
        result,
        maps,
    } = match s.layers.first_height {
        Some(first) if !paper => {
            crate::layers::add_layers_with(&core_mesh, core_topology, first, &s.layers)?
        }
        target => {
            // The paper's mode rebuilds its maps at every pillow.
            drop(core_topology);
            crate::paper_layers::add_paper_layers(
                &core_mesh,
                &s.layers.paper_steps,
                target,
                s.core.smooth.feature_angle_deg,
            )?
        }
    };
    drop(core_mesh);
    timings.push(StageTime::since("layers", t));
    Ok(Drawn {
        core,
        mesh,
        maps,
        layers: Some((layer, first_layer, result)),
        timings,
    })
}

/// The boundary layers failed (`failure`) on a core whose corners were
/// repaired (see `SmoothResult::repaired`): core and layers are built again
/// without the repairs, as the untangling was before them, so that no run
/// that meshed before them fails now (the Reichstag case on 1.2 m cells:
/// its roof–dome hook, once spread, left the layers an inverted cell). If
/// that fails too, the first failure is the run's error.
fn without_corner_repairs(
    s: &RunSettings,
    img: &image::DynamicImage,
    failure: ArchmeshError,
    first_timings: Vec<StageTime>,
    progress: &mut dyn Progress,
) -> Result<Drawn, ArchmeshError> {
    let mut opts = s.core.clone();
    opts.smooth.corner_repairs = false;
    opts.smooth.spread_chamfers = false;
    let rebuilt = field_again(s, img)
        .and_then(|field| crate::pipeline::mesh_field_keeping_topology(field, &opts, progress));
    let Ok((core, _)) = rebuilt else {
        return Err(failure);
    };
    let Ok(mut drawn) = with_layers(s, core, progress) else {
        return Err(failure);
    };
    let note = format!(
        "the boundary layers failed on the core with its corners repaired ({failure}); core and layers were built again without the repairs"
    );
    drawn.core.retries.push(note.clone());
    drawn.core.warnings.push(note);
    let mut timings = first_timings;
    timings.append(&mut drawn.timings);
    drawn.timings = timings;
    Ok(drawn)
}

/// The core's variants are judged before the boundary layers (see
/// `CoreOptions::retry_below_quality`), but the layers can spoil a corner
/// whose chamfer was spread (a skyline at 2.8 m cells: worst scaled
/// Jacobian 0.03 with layers, 0.34 when the chamfers are left). So when
/// the layered mesh's worst quad is below that bound and chamfers were
/// spread, core and layers are built again without spreading them, and the
/// better layered mesh is kept (the first of equals). Not when that worst
/// quad is far from every spread chamfer (see `pipeline::far_from_sites`).
/// The second run's times are added to the first's.
fn without_chamfer_spreading_if_better(
    s: &RunSettings,
    img: &image::DynamicImage,
    first: Drawn,
    progress: &mut dyn Progress,
) -> Result<Drawn, ArchmeshError> {
    let bound = s.core.retry_below_quality;
    let spread = first.core.untangle.spread.chamfer_points;
    if first.layers.is_none() || spread == 0 || bound <= 0.0 {
        return Ok(first);
    }
    let (first_worst, at) = crate::pipeline::worst_quad(&first.mesh);
    if first_worst >= bound
        || crate::pipeline::far_from_sites(
            at / s.field.pixel_size,
            &first.core.untangle.spread.chamfer_sites,
            first.core.start_cell_px,
        )
    {
        return Ok(first);
    }
    let mut opts = s.core.clone();
    opts.smooth.spread_chamfers = false;
    let second = field_again(s, img)
        .and_then(|field| crate::pipeline::mesh_field_keeping_topology(field, &opts, progress))
        .and_then(|(core, _)| with_layers(s, core, progress));
    let (mut kept, note) = match second {
        Ok(second) => {
            let (worst, _) = crate::pipeline::worst_quad(&second.mesh);
            let mut timings = first.timings.clone();
            timings.extend(second.timings.iter().cloned());
            let better = worst > first_worst;
            let note = format!(
                "the layered mesh's worst scaled Jacobian was {first_worst:.3} (below {bound}) with {spread} chamfer points spread; without spreading them it is {worst:.3}: {}",
                if better { "kept that" } else { "kept the first" }
            );
            let mut kept = if better { second } else { first };
            kept.timings = timings;
            (kept, note)
        }
        Err(e) => (first, format!("the layered mesh's worst scaled Jacobian was {first_worst:.3} (below {bound}); building it without spreading chamfers failed ({e}), so the first is kept")),
    };
    kept.core.retries.push(note.clone());
    kept.core.warnings.push(note);
    Ok(kept)
}

/// The field once more, for a rebuild of the core after the layers: derived
/// again from the decoded image, which the preview keeps anyway, rather
/// than held through the layers. The rebuild's level stage then cleans it
/// as the first core's did, so both cores start from the same pixels.
/// Held, its 4 bytes a pixel were a third of the peak heap (60 of 195 MB
/// on the Reichstag at 0.1 m cells, a 6280 × 2400 px drawing).
fn field_again(
    s: &RunSettings,
    img: &image::DynamicImage,
) -> Result<crate::field::Field, ArchmeshError> {
    crate::field::field_from_image(img, &s.field, &s.image)
}

/// A run's mesh, rebuilt from starting cells half the size when it fails the
/// solvers' own checks (see `CoreOptions::finer_on_failed_checks`): the
/// finer mesh is written if it passes them, else the first is built again
/// and written as before. Each rebuild is reported, and the earlier builds'
/// stage times come first in the report's.
pub fn run_mesh(s: &RunSettings, progress: &mut dyn Progress) -> Result<RunOutcome, ArchmeshError> {
    crate::output::refuse_unusable_out_dir(&s.out_dir, &s.image)?;
    let first = Earlier::default();
    let (failures, cell_m, timings) = match attempt(s, progress, &first, true)? {
        Attempt::Written(outcome) => return Ok(*outcome),
        Attempt::FailsChecks {
            failures,
            start_cell_m,
            timings,
        } => (failures, start_cell_m, timings),
    };
    let half = cell_m / 2.0;
    let tried = format!(
        "the mesh on {cell_m:.3e} m starting cells fails the solvers' checks ({}); rebuilt from {half:.3e} m cells",
        failures.join("; ")
    );
    let mut finer = s.clone();
    finer.core.level.cell_size = Some(half);
    finer.core.level.level = None;
    let earlier = Earlier {
        notes: vec![format!("{tried}, which pass them")],
        timings: timings.clone(),
    };
    let (outcome, finer_timings) = match attempt(&finer, progress, &earlier, true) {
        Ok(Attempt::Written(outcome)) => return Ok(*outcome),
        Ok(Attempt::FailsChecks {
            failures, timings, ..
        }) => (
            format!("which fail them too ({})", failures.join("; ")),
            timings,
        ),
        Err(e) => (format!("which failed ({e})"), Vec::new()),
    };
    let mut timings = earlier.timings;
    timings.extend(finer_timings);
    let again = Earlier {
        notes: vec![format!("{tried}, {outcome}; the first mesh is kept")],
        timings,
    };
    match attempt(s, progress, &again, false)? {
        Attempt::Written(outcome) => Ok(*outcome),
        // Not reached: a build that may not stop writes its mesh.
        Attempt::FailsChecks { failures, .. } => {
            Err(ArchmeshError::SolverChecks(failures.join("; ")))
        }
    }
}

/// What the builds before this one left for its report.
#[derive(Default)]
struct Earlier {
    notes: Vec<String>,
    timings: Vec<StageTime>,
}

/// What one build of a run came to.
enum Attempt {
    Written(Box<RunOutcome>),
    /// The mesh fails the solvers' checks and may be rebuilt finer: nothing
    /// was written (the staged preview is removed).
    FailsChecks {
        failures: Vec<String>,
        start_cell_m: f64,
        timings: Vec<StageTime>,
    },
}

/// One build of the run's mesh, written unless `may_stop` and the mesh
/// fails the solvers' checks with starting cells of 2 px or more (and
/// `finer_on_failed_checks` on).
fn attempt(
    s: &RunSettings,
    progress: &mut dyn Progress,
    earlier: &Earlier,
    may_stop: bool,
) -> Result<Attempt, ArchmeshError> {
    let (core, img) = mesh_image(&s.image, &s.field, &s.core, progress)?;
    // The colour labels outlive the image (dropped after the preview).
    let colors = if s.patches.by_color.is_empty() {
        None
    } else {
        Some(crate::patch_colors::label_pixels(
            &img,
            &s.patches.by_color,
            s.field.pixel_size,
            &s.image,
        )?)
    };
    // Both rebuilds below are for a repaired core with layers.
    let layered = !s.layers.paper_steps.is_empty() || s.layers.first_height.is_some();
    let rebuildable = layered && core.report.untangle.repaired();
    let core_timings = core.report.timings.clone();
    let drawn = match (with_layers(s, core, progress), rebuildable) {
        (Ok(first), true) => without_chamfer_spreading_if_better(s, &img, first, progress)?,
        (Ok(first), false) => first,
        (Err(e), true) => without_corner_repairs(s, &img, e, core_timings, progress)?,
        (Err(e), false) => return Err(e),
    };
    let Drawn {
        mut core,
        mesh: drawn,
        maps,
        layers,
        mut timings,
    } = drawn;
    for note in &earlier.notes {
        core.retries.push(note.clone());
        core.warnings.push(note.clone());
    }
    progress.stage("preview");
    // The preview shows the drawing with its mesh; the far field is plain rectangles.
    // One ring of the drawn mesh serves the preview's focus and the
    // extension; the preview lists the mesh's edges from its point → quads
    // map, then drops it.
    let Topology { around, ring } = maps.unwrap_or_else(|| Topology::new(&drawn));
    let t = Instant::now();
    // The picture is drawn and encoded a band of rows at a time, straight
    // into its (temporary) file, now rather than at the end: neither the
    // canvas nor the PNG's bytes are held (3.1 and 1–1.6 MB at 66k quads,
    // beside the mesh; the PNG's bytes were also held through the writes).
    let mut staged = Staged::new();
    {
        // The grey copy of a colour drawing goes with the picture.
        let grey = grey_of(&img);
        let picture = preview_picture(&drawn, &around, &ring, &grey, s.field.pixel_size);
        drop(around);
        staged.file(&s.out_dir.join("preview.png"), |w| write_png(&picture, w))?;
    }
    timings.push(StageTime::since("preview", t));
    drop(img);
    // The boundary edges the patches need: the extension's check finds them,
    // or the ring has them.
    let (mut mesh, extension, boundary) = match &s.extension {
        Some(opts) => {
            progress.stage("extend");
            let t = Instant::now();
            let (m, r) =
                crate::extend::extend_owned_with(drawn, &ring, opts, &s.patches.wall_sides())?;
            let (_, boundary) =
                m.sanity_check_keeping_boundary()
                    .map_err(|defect| ArchmeshError::Defect {
                        stage: "extend",
                        defect,
                    })?;
            timings.push(StageTime::since("extend", t));
            drop(ring);
            (m, Some(r), boundary)
        }
        // The drawn mesh is the final one: its ring holds the edges.
        None => (drawn, None, ring.into_boundary_edges()),
    };
    progress.stage("quality");
    let t = Instant::now();
    let quality = mesh_quality_with(&mesh.points, &mesh.quads, &QualityOptions::default());
    timings.push(StageTime::since("quality", t));
    let patches = crate::patches::assign_with(&mesh, boundary, &s.patches, colors.as_ref());
    drop(colors);
    let mut extra = Vec::new();
    let mut layer_report = None;
    let mut unresolved_points = 0;
    if let Some((layer, first_layer, result)) = layers {
        // The extension appends its points and quads after the drawn ones,
        // so the layer cells keep their indices and positions in `mesh`.
        let l = Layered {
            mesh,
            layer,
            first_layer,
            result,
            maps: None,
        };
        let estimate = s
            .yplus
            .as_ref()
            .map(|r| move |y: f64| crate::yplus::yplus_of(r, y).unwrap_or(f64::NAN));
        let estimate_dyn = estimate.as_ref().map(|f| f as &dyn Fn(f64) -> f64);
        let (report, yplus_cells) =
            crate::layers::layer_report(&l, &quality.per_cell, estimate_dyn);
        // Cells added by the extension follow the drawn ones: layer 0, no y+.
        // Sized exactly: a resize past the length doubles the capacity.
        let n = l.mesh.quads.len();
        let mut layer: Vec<f32> = Vec::with_capacity(n);
        layer.extend(l.layer.iter().map(|&k| k as f32));
        layer.resize(n, 0.0);
        extra.push(CellField {
            name: "layer".into(),
            values: layer,
        });
        if s.yplus.is_some() {
            let mut values = crate::output::single(yplus_cells);
            values.reserve_exact(n.saturating_sub(values.len()));
            values.resize(n, f32::NAN);
            extra.push(CellField {
                name: "yplus".into(),
                values,
            });
        }
        layer_report = Some(report);
        unresolved_points = l.result.unresolved_points;
        mesh = l.mesh;
    }
    let core_cell_px = core.start_cell_px;
    let mut report = build_report(s, &mesh, &patches, quality, core, timings);
    // From here on the model holds the mesh, its patches and the per-cell
    // metrics; report.json needs only the statistics. The model takes the
    // mesh and the metrics over, dropping each as it is converted, so that
    // they and the model are not all held at once (at 0.6M quads they were
    // 55 and 50 MB beside its 110 MB: the run's peak).
    report.quality.vertex_scaled_jacobian = Vec::new();
    let per_cell = std::mem::take(&mut report.quality.per_cell);
    let t = Instant::now();
    let model = to_model(mesh, &patches, per_cell, extra);
    report.timings.push(StageTime::since("model", t));
    let patches_unused = patches.unused_colors.clone();
    drop(patches);
    if unresolved_points > 0 {
        report.warnings.push(format!(
            "the boundary layer's insertion did not converge at {unresolved_points} wall points (their cells stay below a corner sine of 0.3); see worst_cells"
        ));
    }
    for &k in &patches_unused {
        let c = &s.patches.by_color[k];
        report.warnings.push(format!(
            "colour patch `{}` ({:?}): its pixels touch no wall face, so it has no faces; draw the colour on the solid's outline",
            c.patch.name, c.color
        ));
    }
    let poor = report.stages.smooth.poor_quads_left;
    if poor > 0 {
        report.warnings.push(format!(
            "smoothing did not bring {poor} quads above a scaled Jacobian of 0.6 within its sweeps; see worst_cells"
        ));
    }
    report.boundary_layer = layer_report;
    report.yplus_sizing = s.yplus;
    report.extension = extension;

    progress.release_freed_memory();
    progress.stage("checks");
    let t = Instant::now();
    let checked = crate::output::check_model(&model)?;
    report.timings.push(StageTime::since("checks", t));
    // Returning below drops `staged`: the preview is not renamed into place.
    let failures = checked.checks.failures();
    let finer_px = core_cell_px / 2.0;
    if !failures.is_empty() && may_stop && s.core.finer_on_failed_checks && finer_px >= 1.0 {
        return Ok(Attempt::FailsChecks {
            failures,
            start_cell_m: core_cell_px * s.field.pixel_size,
            timings: report.timings,
        });
    }
    if !failures.is_empty() && s.output.require_solver_checks {
        return Err(ArchmeshError::SolverChecks(format!(
            "the mesh fails the solvers' own checks ({}); nothing was written. A finer cell_size or more refine_levels near that wall usually mends it; without require_solver_checks the mesh is written with warnings",
            failures.join("; ")
        )));
    }
    progress.stage("write");
    let preview_writes = staged.written.len();
    let t = Instant::now();
    stage_mesh_files(&mut staged, &s.out_dir, &checked, &s.output, &s.title)?;
    report.timings.push(StageTime::since("write", t));
    let crate::output::CheckedModel { checks, .. } = checked;
    report.warnings.extend(checks.warnings());
    report.solver_checks = Some(checks);
    // The mesh files', for their writers' throughput.
    report.writes = staged.written[preview_writes..].to_vec();
    // The earlier builds' stage times first: the run took them all.
    report.timings.splice(0..0, earlier.timings.iter().cloned());
    let json = serde_json::to_vec_pretty(&report)
        .map_err(|e| ArchmeshError::Model(format!("report.json: {e}")))?;
    staged.file(&s.out_dir.join("report.json"), |w| w.write_all(&json))?;
    let files = staged.commit()?;
    Ok(Attempt::Written(Box::new(RunOutcome { files, report })))
}

fn build_report(
    s: &RunSettings,
    mesh: &QuadMesh,
    patches: &crate::patches::Assignment,
    quality: QualityReport,
    core: CoreReport,
    timings: Vec<StageTime>,
) -> RunReport {
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in &mesh.points {
        lo = [lo[0].min(p.x), lo[1].min(p.y)];
        hi = [hi[0].max(p.x), hi[1].max(p.y)];
    }
    let counts = patches
        .patches
        .iter()
        .enumerate()
        .map(|(i, p)| PatchCount {
            name: p.name.clone(),
            kind: p.kind,
            faces: patches
                .patch_of
                .iter()
                .filter(|&&q| q as usize == i)
                .count(),
        })
        .collect();
    let worst_cells = worst_quads(mesh, &quality, 10)
        .into_iter()
        .map(|(cell, sj, c)| WorstCell {
            cell,
            scaled_jacobian: sj,
            x: c.x,
            y: c.y,
        })
        .collect();
    RunReport {
        boundary_layer: None,
        yplus_sizing: None,
        extension: None,
        solver_checks: None,
        writes: Vec::new(),
        worst_cells,
        archmesh_version: env!("CARGO_PKG_VERSION"),
        title: s.title.clone(),
        image: s.image.display().to_string(),
        pixel_size: s.field.pixel_size,
        cells: mesh.quads.len(),
        points: mesh.points.len(),
        boundary_edges: patches.edges.len(),
        area: mesh.area(),
        bounds: [lo[0], lo[1], hi[0], hi[1]],
        patches: counts,
        quality,
        warnings: core.warnings.clone(),
        stages: core,
        timings,
    }
}

/// The drawing in grey: its own pixels when it is grey already.
fn grey_of(img: &image::DynamicImage) -> std::borrow::Cow<'_, image::GrayImage> {
    match img.as_luma8() {
        Some(grey) => std::borrow::Cow::Borrowed(grey),
        None => std::borrow::Cow::Owned(img.to_luma8()),
    }
}

/// The preview, zoomed on the wall point with the sharpest turn, with the
/// worst cell by the paper's scaled Jacobian marked (the far field, added
/// after, is rectangles).
fn preview_picture<'a>(
    mesh: &QuadMesh,
    around: &PointQuads,
    ring: &BoundaryRing,
    grey: &'a image::GrayImage,
    pixel_size: f64,
) -> crate::preview::Picture<'a> {
    let extent = [
        0.0,
        0.0,
        grey.width() as f64 * pixel_size,
        grey.height() as f64 * pixel_size,
    ];
    let focus = sharpest_wall_point(mesh, ring)
        .unwrap_or(glam::DVec2::new(0.5 * extent[2], 0.5 * extent[3]));
    crate::preview::Picture::new(
        Some(grey),
        extent,
        crate::preview::PreviewMesh {
            points: &mesh.points,
            quads: &mesh.quads,
            around: Some(around),
        },
        focus,
        &Default::default(),
    )
    .with_mark(crate::pipeline::worst_quad(mesh).1)
}

/// Canvas rows drawn and encoded at a time: each of the two buffers (one
/// encoded while the next is drawn) is 3 · 1600 · 64 bytes (0.3 MB) at the
/// default width, where the whole canvas is 5.9 MB.
const PREVIEW_BAND_ROWS: usize = 64;

/// The picture as a PNG into `w`, drawn and compressed a band of rows at
/// a time. One filter for every row: the default tries all five per row,
/// which took 40 % more time for the same size (Paeth suits the flat
/// colour and thin lines; Up or Sub alone gave files half as large again).
fn write_png(
    picture: &crate::preview::Picture<'_>,
    w: &mut dyn std::io::Write,
) -> std::io::Result<()> {
    use std::io::Write;
    let mut encoder = png::Encoder::new(w, picture.width(), picture.height());
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Fast);
    encoder.set_filter(png::Filter::Paeth);
    let mut writer = encoder.write_header().map_err(io_error)?;
    // Chunks of 64 KiB, not the crate's 4 KiB: fewer IDAT headers, and a
    // buffer well below the band's.
    let mut stream = writer.stream_writer_with_size(1 << 16).map_err(io_error)?;
    picture.in_bands(PREVIEW_BAND_ROWS, |rows| stream.write_all(rows))?;
    stream.finish().map_err(io_error)?;
    // The stream ends the image data; the writer writes the IEND chunk
    // (its drop would too, but would drop a failure with it).
    writer.finish().map_err(io_error)
}

/// The encoder's error as an I/O error, keeping a write's own (a full disk
/// stays one).
fn io_error(e: png::EncodingError) -> std::io::Error {
    match e {
        png::EncodingError::IoError(io) => io,
        other => std::io::Error::other(other),
    }
}

fn sharpest_wall_point(
    mesh: &QuadMesh,
    ring: &crate::topology::BoundaryRing,
) -> Option<glam::DVec2> {
    let mut best: Option<(f64, u32)> = None;
    for v in 0..mesh.points.len() as u32 {
        if !ring.is_boundary(v) || !mesh.tags[v as usize].wall || mesh.tags[v as usize].frame != 0 {
            continue;
        }
        let p = mesh.points[ring.prev[v as usize] as usize];
        let q = mesh.points[v as usize];
        let w = mesh.points[ring.next[v as usize] as usize];
        let turn = (q - p).normalize_or_zero().dot((w - q).normalize_or_zero());
        if best.is_none_or(|(t, _)| turn < t) {
            best = Some((turn, v));
        }
    }
    best.map(|(_, v)| mesh.points[v as usize])
}

/// The `n` worst quads by the paper's scaled Jacobian: (quad, value, centre).
pub fn worst_quads(
    mesh: &QuadMesh,
    quality: &QualityReport,
    n: usize,
) -> Vec<(usize, f64, glam::DVec2)> {
    let sj = quality
        .per_cell
        .column(crate::quality::Metric::ScaledJacobian);
    let idx = lowest(sj.len(), |q| sj[q], n);
    idx.into_iter()
        .map(|q| {
            let c = mesh.corners(q);
            (q, sj[q], 0.25 * (c[0] + c[1] + c[2] + c[3]))
        })
        .collect()
}

/// The indices of the `n` lowest of `len` values, lowest first, ties to the lower
/// index (a full stable sort's first n). Only the n are sorted: sorting
/// every quad cost 0.4 s of a 3.5M-quad run.
fn lowest(len: usize, value: impl Fn(usize) -> f64, n: usize) -> Vec<usize> {
    let by_value = |a: &usize, b: &usize| value(*a).total_cmp(&value(*b)).then(a.cmp(b));
    let mut idx: Vec<usize> = (0..len).collect();
    let n = n.min(idx.len());
    if n > 0 && n < idx.len() {
        idx.select_nth_unstable_by(n - 1, by_value);
    }
    idx.truncate(n);
    idx.sort_unstable_by(by_value);
    idx
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The n lowest are a stable full sort's first n, ties included.
        #[test]
        fn lowest_takes_a_stable_sorts_first_n(
            values in proptest::collection::vec(prop_oneof![Just(0.5), -1.0f64..1.0], 0..60),
            n in 0usize..70,
        ) {
            let mut all: Vec<usize> = (0..values.len()).collect();
            all.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
            all.truncate(n);
            prop_assert_eq!(lowest(values.len(), |i| values[i], n), all);
        }
    }
}
