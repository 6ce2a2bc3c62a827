//! Boundary layers sized for y+ (paper §Pillowing), direct mode: the wall
//! points are pillowed N times at once, layer k at height
//! h₁·(rᵏ − 1)/(r − 1) along the bisector of the adjacent wall normals (with
//! the mitre length at corners), so the first-layer height is exact on
//! straight walls. The core mesh behind the layers is then smoothed with the
//! layer points frozen, which moves the first core cells out of the way.
//!
//! Layers grow from the solids' contours only; walls on the image frame
//! (the ground) keep their first core cell.

use crate::mesh::{MeshDefect, QuadMesh, COLLAPSED_EDGE_RATIO};
use crate::pillow::{
    pillow, restack, wall_offsets_with, with_corner_blocks, with_fan_tips, with_leaning_neighbours,
    Pillowed, WallOffsets,
};
use crate::quality::{paper_stats, skew_within, PaperStats, PerCell};
use crate::room::{make_room, WallSegment};
use crate::smooth::{min_corner_sine, move_quality, relax_free, SmoothOptions};
use crate::topology::{points_within_rings, points_within_rings_listed, BoundaryRing, Topology};
use crate::ArchmeshError;
use glam::DVec2;
use rayon::prelude::*;

/// Options of the boundary-layer stage.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LayerOptions {
    /// Height of the first layer (wall to the top of the first cell), metres.
    /// For a cell-centred solver this is 2y of the y+ sizing. None: no layers.
    pub first_height: Option<f64>,
    /// Number of layers N. Default 10.
    pub layers: u32,
    /// Growth ratio r between consecutive layer heights. Default 1.2.
    pub growth: f64,
    /// Smoothing sweeps of the core mesh behind the layers. Default 10.
    pub smoothing_iterations: u32,
    /// The paper's mode: per layer (entry 0 at the wall) the smoothing
    /// steps and step size that give it its thickness; `layers` and
    /// `growth` are then unused and `first_height` is only the report's
    /// target. Empty (the default): the direct mode.
    pub paper_steps: Vec<crate::paper_layers::PaperStep>,
    /// Frame sides that take layers as the solids' walls do (a bit set of
    /// `Side` bits; the settings set those whose patch is a wall, the
    /// ground, when `boundary_layer.frame_walls` is on). Default 0: the
    /// layers grow on the solids' contours only. Direct mode only.
    pub frame_walls: u8,
}

impl Default for LayerOptions {
    fn default() -> Self {
        LayerOptions {
            first_height: None,
            layers: 10,
            growth: 1.2,
            smoothing_iterations: 10,
            paper_steps: Vec::new(),
            frame_walls: 0,
        }
    }
}

/// The core behind the frozen layers stops moving a point once its step is
/// below 1 % of its shortest edge: that cuts the stage by a third on the
/// skyline and by half on the coarse Reichstag, and the validation figures
/// stay within their tolerances. 3 % saved a little more but let the worst
/// cell at a roof corner of the 4.6M-quad Reichstag fall from SJ 0.57 to
/// 0.45 (1 %: 0.55).
const CORE_CONVERGED_STEP: f64 = 0.01;

/// The most layers allowed.
pub const MAX_LAYERS: u32 = 100;

/// Refuses, before any layer is inserted, layers that would take the mesh
/// past `max_cells`: `layers` cells on each boundary edge that takes them
/// (a floor: corner blocks add more). The core's estimate counts no layer
/// cells, and without an extension nothing else counted them (100 layers
/// over 1,800 wall edges wrote 180,000 cells past `--max-cells 20000`).
pub fn refuse_too_many_cells(
    mesh: &QuadMesh,
    ring: &BoundaryRing,
    layers: u32,
    frame_walls: u8,
    max_cells: u64,
) -> Result<(), ArchmeshError> {
    let edges = ring
        .edges()
        .filter(|&[a, b]| crate::pillow::is_layer_edge(&mesh.tags, a, b, frame_walls))
        .count() as u64;
    let added = edges * u64::from(layers);
    let total = mesh.quads.len() as u64 + added;
    if total <= max_cells {
        return Ok(());
    }
    Err(ArchmeshError::Option {
        key: "max_cells".into(),
        why: format!(
            "the boundary layers would take the mesh to at least {total} cells ({layers} layers on {edges} wall edges), more than {max_cells}; use fewer --layers, coarsen the wall cells (a larger --wall-cell-size or fewer --refine-levels) or raise --max-cells"
        ),
    })
}

/// What the stage did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LayerResult {
    pub layers: u32,
    pub first_height: f64,
    pub growth: f64,
    /// Total thickness on a straight wall, metres.
    pub total_thickness: f64,
    /// Layer quads (wall faces × layers).
    pub cells: usize,
    /// Wall points where the stack was compressed to fit a small core cell.
    pub compressed_points: usize,
    /// Wall points whose cells were still poor when the bounded insertion
    /// attempts ran out (0 when the insertion converged).
    pub unresolved_points: usize,
    /// Wall points beside the tips of acute solid spikes moved towards the
    /// tip before the layers went in (`spike::slide_to_tips`).
    pub tip_points_slid: usize,
    /// Spike tips whose stacks make a fan with their neighbours' (no mitre).
    pub fan_tips: usize,
    /// The paper's mode: the thickness each layer reached (layer 1 first).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub paper: Vec<crate::paper_layers::PaperLayerThickness>,
    /// Points the smoother looked at while the core relaxed behind the
    /// layers, over every insertion attempt (see `RelaxStats::looks`).
    pub smoother_looks: usize,
    /// Insertion attempts (each after the first compresses the stacks the
    /// last left poor).
    pub attempts: usize,
    /// The later attempts that moved the last attempt's stacks in place,
    /// its connectivity kept, rather than pillowing the core anew.
    pub restacked_attempts: usize,
}

/// Checks the options (errors name the key).
pub fn check(opts: &LayerOptions) -> Result<(), ArchmeshError> {
    let bad = |key: &str, why: String| {
        Err(ArchmeshError::Option {
            key: key.into(),
            why,
        })
    };
    if let Some(h) = opts.first_height {
        if !(h.is_finite() && h > 0.0) {
            return bad(
                "boundary_layer.first_height",
                format!("{h} must be a finite height > 0 in metres"),
            );
        }
    }
    if opts.layers == 0 || opts.layers > MAX_LAYERS {
        return bad(
            "boundary_layer.layers",
            format!("{} must be between 1 and {MAX_LAYERS}", opts.layers),
        );
    }
    if !(opts.growth.is_finite() && (1.0..=3.0).contains(&opts.growth)) {
        return bad(
            "boundary_layer.growth",
            format!("{} must be a ratio between 1 and 3", opts.growth),
        );
    }
    Ok(())
}

/// Cumulative heights of the layer tops, metres.
pub fn layer_heights(first: f64, growth: f64, layers: u32) -> Vec<f64> {
    let mut out = Vec::with_capacity(layers as usize);
    let (mut t, mut sum) = (first, 0.0);
    for _ in 0..layers {
        sum += t;
        out.push(sum);
        t *= growth;
    }
    out
}

/// The mesh with layers, each quad's layer (0 = core, 1 = at the wall) and
/// the wall edge under each first-layer quad.
pub struct Layered {
    pub mesh: QuadMesh,
    pub layer: Vec<u32>,
    /// (quad, wall edge) of every first-layer quad.
    pub first_layer: Vec<(u32, [u32; 2])>,
    pub result: LayerResult,
    /// The maps of `mesh` (point → quads and the boundary ring), when the
    /// insertion built them (its last check did), so the stages after need
    /// not build them again.
    pub maps: Option<Topology>,
}

/// Inserts the layers into a core mesh (metres).
pub fn add_layers(
    mesh: &QuadMesh,
    first: f64,
    opts: &LayerOptions,
) -> Result<Layered, ArchmeshError> {
    add_layers_with(mesh, Topology::new(mesh), first, opts)
}

/// [`add_layers`] with the maps of the core's quads already at hand.
///
/// The core behind the layers relaxes with a converged-step tolerance
/// first; should the insertion still leave a folded cell, it runs again
/// with every step taken before the run is refused, so the tolerance never
/// refuses a mesh the full relax would give. (Which stacks get compressed
/// depends on the relaxed core, so a small change there can decide a
/// marginal case either way.)
pub fn add_layers_with(
    mesh: &QuadMesh,
    topo: Topology,
    first: f64,
    opts: &LayerOptions,
) -> Result<Layered, ArchmeshError> {
    // The wall points beside spike tips move first, once for both
    // insertions: the stacks' directions and the core the layers stand on
    // are those of the moved points.
    let tips = crate::spike::slide_to_tips(mesh, &topo, first, opts.frame_walls);
    let mesh = tips.moved.as_ref().unwrap_or(mesh);
    let reuse = Reuse::Restack;
    insert(
        mesh,
        &topo,
        &tips,
        first,
        opts,
        (CORE_CONVERGED_STEP, reuse),
    )
    .or_else(|_| insert(mesh, &topo, &tips, first, opts, (0.0, reuse)))
}

/// How a later insertion attempt gets its mesh: the last one restacked in
/// place where its connectivity allows (the run's way), or a new pillow
/// each time (the plain way, which the tests hold the first to).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reuse {
    Restack,
    #[cfg_attr(not(test), allow(dead_code))]
    Repillow,
}

/// One insertion into `mesh` (the core with `tips`' points moved), the core
/// relaxing with `converged_step`, later attempts made the `reuse` way.
fn insert(
    mesh: &QuadMesh,
    topo: &Topology,
    tips: &crate::spike::Tips,
    first: f64,
    opts: &LayerOptions,
    (converged_step, reuse): (f64, Reuse),
) -> Result<Layered, ArchmeshError> {
    let heights = layer_heights(first, opts.growth, opts.layers);
    let total = heights.last().copied().unwrap_or(0.0);
    let offsets = with_corner_blocks(
        mesh,
        &topo.ring,
        wall_offsets_with(mesh, &topo.ring, opts.frame_walls),
        BLOCK_MAX_OFF_SQUARE_DEG,
        BLOCK_MAX_ACUTE_DEG,
    );
    let offsets = with_leaning_neighbours(mesh, &topo.ring, offsets, LEAN_MAX_TURN_DEG);
    let offsets = with_fan_tips(offsets, &tips.fans);
    refuse_unfit(mesh, topo, &offsets, total)?;
    let mut scale = vec![1.0; mesh.points.len()];
    let old_points = mesh.points.len();
    let smooth = SmoothOptions {
        iterations: opts.smoothing_iterations,
        converged_step,
        ..Default::default()
    };
    // Insert at full height, let the core relax behind the frozen layers,
    // and compress the stack only at the wall points of cells that still
    // end up inverted; a bounded number of times.
    // Later attempts change the stack only at the compressed wall points,
    // so only the core near them is relaxed again; the rest keeps the
    // previous attempt's relaxed positions (the core's points keep their
    // indices, whatever blocks appear).
    let mut attempt = 0;
    let mut smoother_looks = 0;
    let rings = heights.len() + RELAX_AGAIN_RINGS;
    let mut last: Option<Attempt> = None;
    let mut restacked = 0;
    let (out, topo_l, unresolved) = loop {
        attempt += 1;
        let (mut out, topo_l, near, changed) = match last.take() {
            None => {
                let (out, maps) = pillowed_with_room(mesh, topo, (&offsets, &heights, &scale));
                // The wall points and every core point make_room moved (a
                // stack as high as a few cells pushes points beyond the
                // rings of the walls).
                let disturbed: Vec<u32> = (0..old_points)
                    .into_par_iter()
                    .filter(|&v| offsets.is_wall(v) || out.mesh.points[v] != mesh.points[v])
                    .map(|v| v as u32)
                    .collect();
                let near = points_within_rings(&out.mesh, &maps.around, &disturbed, rings);
                (out, maps, near, None)
            }
            Some(last) => again_near(mesh, topo, (&offsets, &heights, &scale), last, reuse),
        };
        restacked += changed.is_some() as usize;
        let layered = &mut out.mesh;
        // Only the core near the stacks relaxes: the rest was smoothed by
        // the stage before, or keeps the last attempt's positions.
        let frozen: Vec<bool> = (0..layered.points.len())
            .into_par_iter()
            .map(|v| v >= old_points || offsets.is_wall(v) || !near[v])
            .collect();
        smoother_looks += relax_free(layered, &topo_l, &frozen, &smooth).looks;
        let poor = match changed {
            None => poor_quads(
                &out,
                mesh.quads.len(),
                (0..out.mesh.quads.len() as u32).into_par_iter(),
            ),
            Some((unchanged, changed)) => {
                let mut poor = poor_quads(&out, mesh.quads.len(), changed.par_iter().copied());
                poor.extend(unchanged);
                poor
            }
        };
        let squeeze = wall_points_of(&poor);
        if squeeze.is_empty() || attempt == MAX_ATTEMPTS {
            break (out, topo_l, squeeze.len());
        }
        for &v in &squeeze {
            scale[v as usize] *= 0.6;
        }
        last = Some(Attempt {
            out,
            maps: topo_l,
            squeezed: squeeze,
            poor,
        });
    };
    let layered = out.mesh;
    let squeezed = scale.iter().filter(|&&s| s < 1.0).count();
    // The last insertion's map of the layered quads (relaxing moves points only).
    let checked = layered.sanity_check_with(&topo_l);
    if let Err(MeshDefect::Collapsed { quad, ratio }) = checked {
        if out.layer.get(quad as usize).is_some_and(|&l| l > 0) {
            // Thinning the layers, as the general advice says, collapses
            // the cell further.
            return Err(ArchmeshError::Geometry(format!(
                "the first layer ({:.3e} m) is too thin for the wall cells it lines: layer cell {quad}'s shortest edge is {ratio:.1e} of its longest, under the {COLLAPSED_EDGE_RATIO:e} a solver takes; thicken the first layer (a larger yplus or first_height), or add refine_levels so the wall cells are shorter",
                heights.first().copied().unwrap_or(0.0)
            )));
        }
    }
    if let Err(defect) = checked {
        return Err(ArchmeshError::Geometry(format!(
            "the boundary layer ({} layers, {total:.3e} m thick) leaves an invalid cell ({defect}); use fewer layers, a smaller growth or a thinner first layer, or fewer refine_levels so the wall cells are larger",
            opts.layers
        )));
    }
    let first_layer = (0..out.layer.len())
        .into_par_iter()
        .filter(|&q| out.layer[q] == 1)
        .map(|q| (q as u32, out.wall_edge[q - mesh.quads.len()]))
        .filter(|(_, [a, b])| a != b)
        .collect();
    let cells = out.layer.par_iter().filter(|&&l| l > 0).count();
    let result = LayerResult {
        layers: opts.layers,
        first_height: first,
        growth: opts.growth,
        total_thickness: total,
        cells,
        compressed_points: squeezed,
        unresolved_points: unresolved,
        tip_points_slid: tips.slid,
        fan_tips: tips.fans.len(),
        paper: Vec::new(),
        smoother_looks,
        attempts: attempt,
        restacked_attempts: restacked,
    };
    Ok(Layered {
        mesh: layered,
        layer: out.layer,
        first_layer,
        result,
        maps: Some(topo_l),
    })
}

/// An insertion attempt's mesh, its maps (connectivity only), the wall
/// points it compressed and its poor quads (see [`poor_quads`]).
struct Attempt {
    out: Pillowed,
    maps: Topology,
    squeezed: Vec<u32>,
    poor: Vec<(u32, u32)>,
}

/// The last attempt's poor quads that no change since has touched, and
/// the quads it may have changed, ascending.
type Changes = (Vec<(u32, u32)>, Vec<u32>);

/// A later attempt's mesh, before relaxing, with its maps and the points
/// that relax: the core within the rings of the compressed wall points,
/// the only stacks that changed. The rest of the core keeps the last
/// attempt's relaxed positions. The last mesh is restacked in place when
/// its corner blocks stay (its connectivity and maps with them), and the
/// room is made again from the core's positions at the near points alone
/// (each point's move reads only the walls); then the quads that can have
/// changed are those at the near points and at the compressed stacks, and
/// the last attempt's poor quads elsewhere stay poor. Otherwise a new
/// pillow, whose far core points take the last relaxed positions, and
/// every quad is judged again.
fn again_near(
    mesh: &QuadMesh,
    topo: &Topology,
    (offsets, heights, scale): (&WallOffsets, &[f64], &[f64]),
    last: Attempt,
    reuse: Reuse,
) -> (Pillowed, Topology, Vec<bool>, Option<Changes>) {
    let Attempt {
        mut out,
        maps,
        squeezed,
        poor,
    } = last;
    let old_points = mesh.points.len();
    let rings = heights.len() + RELAX_AGAIN_RINGS;
    if reuse == Reuse::Restack && restack(&mut out, mesh, &topo.ring, heights, scale, offsets) {
        let (near, listed) = points_within_rings_listed(&out.mesh, &maps.around, &squeezed, rings);
        let core_near = &listed[..listed.partition_point(|&v| (v as usize) < old_points)];
        for &v in core_near {
            out.mesh.points[v as usize] = mesh.points[v as usize];
        }
        let room = Some(core_near);
        make_room_for_stack(&mut out.mesh, mesh, topo, offsets, heights.len(), room);
        let changed = quads_at(&maps, &listed);
        let unchanged = poor
            .into_iter()
            .filter(|(q, _)| changed.binary_search(q).is_err())
            .collect();
        return (out, maps, near, Some((unchanged, changed)));
    }
    // The last attempt's mesh, maps and verdicts go before the new pillow
    // and its maps are built: at 8.2M quads they are hundreds of MB.
    let relaxed = std::mem::take(&mut out.mesh.points);
    drop((out, maps, poor));
    let (mut out, maps) = pillowed_with_room(mesh, topo, (offsets, heights, scale));
    let near = points_within_rings(&out.mesh, &maps.around, &squeezed, rings);
    out.mesh.points[..old_points]
        .par_iter_mut()
        .zip(&relaxed[..old_points])
        .zip(&near[..old_points])
        .for_each(|((p, &r), &n)| {
            if !n {
                *p = r;
            }
        });
    (out, maps, near, None)
}

/// A new pillow of the core with room made for its stacks everywhere, and
/// its maps.
fn pillowed_with_room(
    mesh: &QuadMesh,
    topo: &Topology,
    (offsets, heights, scale): (&WallOffsets, &[f64], &[f64]),
) -> (Pillowed, Topology) {
    let mut out = pillow(mesh, &topo.ring, heights, scale, offsets);
    make_room_for_stack(&mut out.mesh, mesh, topo, offsets, heights.len(), None);
    let maps = Topology::new(&out.mesh);
    (out, maps)
}

/// The quads at the `points`, each once, ascending. After a restack, the
/// points within the rings of the compressed wall points are all that
/// moved: the core points there were made room for and relax again, and
/// the compressed stacks and blocks lie within as many rings of their wall
/// point as there are layers.
fn quads_at(maps: &Topology, points: &[u32]) -> Vec<u32> {
    let mut quads: Vec<u32> = points
        .par_iter()
        .flat_map_iter(|&v| maps.around.of(v).iter().copied())
        .collect();
    quads.par_sort_unstable();
    quads.dedup();
    quads
}

/// The poor quads among `quads`, each with the wall points whose stacks it
/// compresses (in quad order; a quad with several points once per point):
/// core quads that stay poor behind the layers (judged with edge ratios
/// too, so a core quad squeezed flat counts), at the wall points of their
/// stack corners, and layer quads with a poor corner (layer quads are thin
/// by design, so only their angles count), at their wall edge's ends.
/// Each quad's answer reads its corners alone.
fn poor_quads(
    out: &Pillowed,
    core_quads: usize,
    quads: impl ParallelIterator<Item = u32>,
) -> Vec<(u32, u32)> {
    let Pillowed {
        mesh: layered,
        wall_edge,
        owner,
        ..
    } = out;
    let old_points = layered.points.len() - owner.len();
    quads
        .flat_map_iter(|q| {
            let at = q as usize;
            let p = layered.corners(at);
            let points: Vec<(u32, u32)> = if at < core_quads {
                if move_quality(p) >= POOR_CELL {
                    return Vec::new();
                }
                layered.quads[at]
                    .iter()
                    .filter_map(|&w| (w as usize).checked_sub(old_points))
                    .filter_map(|k| owner.get(k).copied())
                    .map(|w| (q, w))
                    .collect()
            } else if min_corner_sine(p) < POOR_CELL {
                // The ends of a wall edge beside a corner block are the
                // block's points on the wall: their stacks are the corner's.
                wall_edge[at - core_quads]
                    .iter()
                    .map(|&w| match (w as usize).checked_sub(old_points) {
                        Some(k) => (q, owner[k]),
                        None => (q, w),
                    })
                    .collect()
            } else {
                Vec::new()
            };
            points
        })
        .collect()
}

/// The wall points of `poor`, each once, ascending, so the compression per
/// attempt is one factor whatever the number of quads around a point.
fn wall_points_of(poor: &[(u32, u32)]) -> Vec<u32> {
    let mut out: Vec<u32> = poor.par_iter().map(|&(_, w)| w).collect();
    out.par_sort_unstable();
    out.dedup();
    out
}

/// A stack taller than this share of its first core cell's height does not
/// fit there (`refuse_unfit`). It used to be compressed to that share up
/// front, but the core makes room: `make_room_for_stack` moves a point h
/// above a straight wall to s + 2h/3 under a stack s (`room::REACH` = 3),
/// above the stack for any h > 0. The refined rows of the clean-up layer
/// are thin where it was halved (a ninth of it after two refinements), and
/// the up-front share had compressed the first layer to under half its
/// height somewhere on 223 of 404 random skylines (to 8 % at worst);
/// without it, the thinnest first layer of each is within 1.5 % of the
/// target and `checkMesh` passes all 404 as before.
const FIT: f64 = 0.8;
/// A core cell whose worst corner sine stays below this behind the layers
/// has the stack compressed at its wall points.
const POOR_CELL: f64 = 0.3;
/// Concave wall corners within this many degrees of square get a corner
/// block (`pillow::with_corner_blocks`). The block's cells are
/// parallelograms with the corner's angle, so the margin keeps them within
/// the 90±10° the report counts (20° let the occupant's 75° lap corner
/// through: its 36 block cells at 15° took the 6-layer run from 90.9 % to
/// 87.5 % within ±10°).
const BLOCK_MAX_OFF_SQUARE_DEG: f64 = 8.0;
/// Concave wall corners whose fluid angle is this or less (a narrow fluid
/// wedge) get a corner block too. Over random blobs of overlapping
/// ellipses (scripts/blob_sweep.py, seeds 1–40), 6 of the 7 runs that
/// failed `checkMesh` had highly skew faces at a wedge's tip, and 70°
/// mended all 6 (60° mended 3). Judging every mesh the blob sweep writes
/// (seeds 1–80, 560 of them, also where the starting grid does not keep
/// the topology) found two more wedges, of 73° and of 75–80°, whose five
/// mitred layers met at the tip with faces of skewness 4.8; 75° mended
/// one, 80° both. The blocks' parallelograms are off square by up to 90°
/// less this; the occupant's lap corner, about 75°, took its 6-layer run
/// from 90.9 % to 87.5 % of layer cells within ±10° when a block went in
/// there once, but both cases, the validation's variants and the
/// resolution sweep's 20 runs come out the same at 80° as at 70°.
const BLOCK_MAX_ACUTE_DEG: f64 = 80.0;
/// Stacks beside corners turning up to this much lean against the corner's
/// (`pillow::with_leaning_neighbours`), degrees.
const LEAN_MAX_TURN_DEG: f64 = 75.0;
/// Insertions tried before giving up on a valid mesh.
const MAX_ATTEMPTS: usize = 6;
/// An insertion relaxes the core this many quad rings beyond the stacks
/// (around every wall point the first time, around each compressed one
/// later): the room the core made for the stack fades out within three
/// stack heights, less than a cell.
const RELAX_AGAIN_RINGS: usize = 6;

/// Refuses a stack that does not fit next to more than half of the wall
/// points (taller than `FIT` of the first core cell there): the y+ target
/// does not fit this mesh. The stacks that do not fit are not compressed
/// up front: `make_room_for_stack` moves the core out of their way, and
/// only the cells still poor after the relax compress theirs (see `FIT`).
fn refuse_unfit(
    mesh: &QuadMesh,
    topo: &Topology,
    offsets: &WallOffsets,
    total: f64,
) -> Result<(), ArchmeshError> {
    let room = wall_room(mesh, topo, offsets);
    let (mut walls, mut unfit) = (0usize, 0usize);
    let mut worst: Option<(f64, usize, f64)> = None;
    for (v, off) in offsets.iter() {
        walls += 1;
        if off.foot.is_some() {
            continue;
        }
        let reach = total * off.mitre;
        let room = room[v];
        if reach > FIT * room {
            unfit += 1;
            let share = FIT * room / reach;
            if worst.is_none_or(|w| share < w.0) {
                worst = Some((share, v, room));
            }
        }
    }
    match worst {
        Some((_, v, room)) if 2 * unfit > walls => {
            let p = mesh.points[v];
            Err(ArchmeshError::Option {
                key: "boundary_layer".into(),
                why: format!(
                    "the layers ({total:.3e} m thick) do not fit next to {unfit} of {walls} wall points (e.g. at ({:.3}, {:.3}) m the cell is {room:.3e} m high); use fewer layers, a thinner first layer or fewer refine_levels",
                    p.x, p.y
                ),
            })
        }
        _ => Ok(()),
    }
}

/// Moves the core points near the walls out of the stack's way (see
/// `room`): every wall edge carries its two stack vectors; free core points
/// move, frame points slide along their side, frame corners stay; with
/// `only`, only the points it lists.
fn make_room_for_stack(
    layered: &mut QuadMesh,
    core: &QuadMesh,
    topo: &Topology,
    offsets: &WallOffsets,
    layers: usize,
    only: Option<&[u32]>,
) {
    let old = core.points.len();
    // Pillow numbers the duplicates per wall point in point order.
    let outer = |v: u32| {
        offsets
            .rank(v as usize)
            .map(|k| old + k * layers + layers - 1)
    };
    let stack = |v: u32, o: usize| layered.points[o] - core.points[v as usize];
    let walls: Vec<WallSegment> = topo
        .ring
        .edges()
        .filter(|&[a, b]| offsets.is_layer_edge(&core.tags, a, b))
        .filter_map(|[a, b]| {
            Some(WallSegment {
                a: core.points[a as usize],
                b: core.points[b as usize],
                stack_a: stack(a, outer(a)?),
                stack_b: stack(b, outer(b)?),
            })
        })
        .collect();
    let movable = |v: usize| {
        v < old && !offsets.is_wall(v) && !core.tags[v].wall && core.tags[v].frame.count_ones() <= 1
    };
    // Points of the new stacks never move, so the core's tags say it all.
    let slide = |v: usize| match core.tags[v].frame {
        0 => None,
        1 | 2 => Some(DVec2::Y),
        _ => Some(DVec2::X),
    };
    make_room(layered, movable, slide, (&walls, only));
}

/// Per wall point, the height its stack may take and still count as
/// fitting (`refuse_unfit`): the height of its own quads, except at convex
/// corners. There the quads at
/// the corner point are the smallest template pieces of the refined
/// corner cell, while the stack fans out into open fluid; the corner takes
/// the lesser room of its two wall neighbours instead, so the layer keeps
/// its height around the corner rather than pinching to a wedge (the
/// Reichstag's portico corner: 2e-3 m of room against 1.2e-2 m beside it).
fn wall_room(mesh: &QuadMesh, topo: &Topology, offsets: &WallOffsets) -> Vec<f64> {
    let mut room = vec![f64::INFINITY; mesh.points.len()];
    for (v, off) in offsets.iter() {
        room[v] = room_along(mesh, topo, v as u32, off.dir);
    }
    let mut out = room.clone();
    for (v, off) in offsets.iter() {
        if off.foot.is_some() {
            continue;
        }
        let (p, w) = (topo.ring.prev[v], topo.ring.next[v]);
        let pos = |i: u32| mesh.points[i as usize];
        let turn = (pos(v as u32) - pos(p)).perp_dot(pos(w) - pos(v as u32));
        // Fluid on the left of the boundary: a right turn wraps the fluid
        // round a solid corner.
        if turn < 0.0 {
            let beside = room[p as usize].min(room[w as usize]);
            if beside.is_finite() {
                out[v] = room[v].max(beside);
            }
        }
    }
    out
}

/// Distance from wall point v along `dir` to the far side of its quads:
/// the smallest height of its quads measured from v.
fn room_along(mesh: &QuadMesh, topo: &Topology, v: u32, dir: DVec2) -> f64 {
    let p = mesh.points[v as usize];
    topo.around
        .of(v)
        .iter()
        .map(|&q| {
            mesh.quads[q as usize]
                .iter()
                .map(|&w| (mesh.points[w as usize] - p).dot(dir))
                .fold(0.0, f64::max)
        })
        .fold(f64::INFINITY, f64::min)
}

/// Paper Table 2 for the layer cells, and the first-layer heights.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LayerReport {
    pub layers: u32,
    pub cells: usize,
    pub total_thickness: f64,
    pub skew_angle: crate::quality::Stats,
    /// Share of layer cells with skew angle within 90 ± 5°.
    pub skew_within_5deg: f64,
    /// Share within 90 ± 10°.
    pub skew_within_10deg: f64,
    pub quality: PaperStats,
    pub first_height: FirstHeight,
    /// y+ estimated on the first-layer cells from the sizing, when given.
    pub yplus: Option<crate::quality::Stats>,
    /// The paper's mode: steps, step size and the thickness each layer
    /// reached (layer 1, at the wall, first).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub paper_steps: Vec<crate::paper_layers::PaperLayerThickness>,
    /// Points the smoother looked at behind the layers (`LayerResult`).
    pub smoother_looks: usize,
    /// Wall points whose stacks were compressed, and those still poor when
    /// the attempts ran out (`LayerResult`).
    pub compressed_points: usize,
    pub unresolved_points: usize,
    /// Insertion attempts, and the later ones that restacked the last
    /// attempt's mesh in place (`LayerResult`).
    pub attempts: usize,
    pub restacked_attempts: usize,
    /// Wall points moved towards spike tips (`LayerResult`).
    pub tip_points_slid: usize,
    /// Spike tips whose layers round them as a fan (`LayerResult`).
    pub fan_tips: usize,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct FirstHeight {
    pub target: f64,
    pub min: f64,
    pub max: f64,
    pub mean: f64,
    /// Share of wall faces whose first layer is within ±5 % of the target.
    pub within_5pct: f64,
}

/// Height of a first-layer quad [a, b, b′, a′] above its wall edge a→b.
pub fn first_height_of(mesh: &QuadMesh, quad: u32, wall: [u32; 2]) -> f64 {
    let c = mesh.quads[quad as usize];
    let (a, b) = (mesh.points[wall[0] as usize], mesh.points[wall[1] as usize]);
    let top = 0.5 * (mesh.points[c[2] as usize] + mesh.points[c[3] as usize]);
    (b - a).normalize_or_zero().perp_dot(top - a).abs()
}

/// Builds the boundary-layer part of the report; `yplus` maps a wall
/// distance (first cell centre, m) to y+.
pub fn layer_report(
    l: &Layered,
    per_cell: &PerCell,
    yplus: Option<&dyn Fn(f64) -> f64>,
) -> (LayerReport, Vec<f64>) {
    let cells: Vec<u32> = (0..l.layer.len() as u32)
        .filter(|&q| l.layer[q as usize] > 0)
        .collect();
    let heights: Vec<f64> = l
        .first_layer
        .iter()
        .map(|&(q, e)| first_height_of(&l.mesh, q, e))
        .collect();
    let target = l.result.first_height;
    let within = heights
        .iter()
        .filter(|h| ((**h - target) / target).abs() <= 0.05)
        .count() as f64
        / heights.len().max(1) as f64;
    let stats = crate::quality::stats_of(&heights);
    let mut yplus_cells = vec![f64::NAN; l.layer.len()];
    let yplus_stats = yplus.map(|f| {
        let ys: Vec<f64> = l
            .first_layer
            .iter()
            .zip(&heights)
            .map(|(&(q, _), &h)| {
                let y = f(0.5 * h);
                yplus_cells[q as usize] = y;
                y
            })
            .collect();
        crate::quality::stats_of(&ys)
    });
    let quality = paper_stats(per_cell, Some(&cells));
    let report = LayerReport {
        layers: l.result.layers,
        cells: cells.len(),
        total_thickness: l.result.total_thickness,
        skew_angle: quality.skew_angle,
        skew_within_5deg: skew_within(per_cell, Some(&cells), 5.0),
        skew_within_10deg: skew_within(per_cell, Some(&cells), 10.0),
        quality,
        first_height: FirstHeight {
            target,
            min: stats.min,
            max: stats.max,
            mean: stats.avg,
            within_5pct: within,
        },
        yplus: yplus_stats,
        paper_steps: l.result.paper.clone(),
        smoother_looks: l.result.smoother_looks,
        compressed_points: l.result.compressed_points,
        unresolved_points: l.result.unresolved_points,
        attempts: l.result.attempts,
        restacked_attempts: l.result.restacked_attempts,
        tip_points_slid: l.result.tip_points_slid,
        fan_tips: l.result.fan_tips,
    };
    (report, yplus_cells)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::Field;
    use crate::pipeline::{mesh_field, CoreOptions};

    /// An ellipse's centre, half axes (pixels) and turn (radians).
    type Ellipse = (f64, f64, f64, f64, f64);

    /// Overlapping ellipses on a 400 × 500 px drawing of 0.1 m pixels
    /// (centre, half axes and turn in pixels and radians), each pixel's
    /// value from 4 × 4 samples.
    fn blob(ellipses: &[Ellipse]) -> Field {
        let (w, h) = (400usize, 500usize);
        let solid = |x: f64, y: f64| {
            let (col, row) = (x.floor(), (h - 1) as f64 - y.floor());
            ellipses.iter().any(|&(cx, cy, a, b, t)| {
                let (dx, dy) = (col - cx, row - cy);
                let u = dx * t.cos() + dy * t.sin();
                let v = -dx * t.sin() + dy * t.cos();
                (u / a).powi(2) + (v / b).powi(2) <= 1.0
            })
        };
        let mut values = Vec::with_capacity(w * h);
        for j in 0..h {
            for i in 0..w {
                let cover: u32 = (0..16)
                    .map(|s| {
                        let x = i as f64 + ((s % 4) as f64 + 0.5) / 4.0;
                        let y = j as f64 + ((s / 4) as f64 + 0.5) / 4.0;
                        solid(x, y) as u32
                    })
                    .sum();
                values.push((255.0 * (1.0 - cover as f64 / 16.0) - 128.0) as f32);
            }
        }
        Field::from_values(w, h, values, 0.1)
    }

    /// The layers of `field`'s core on `cell` m starting cells refined
    /// `levels` times: 5 layers from 0.04 m, growth 1.2, later attempts
    /// made the `reuse` way.
    fn inserted(field: Field, cell: f64, levels: u32, reuse: Reuse) -> Layered {
        let core_opts = CoreOptions {
            level: crate::level::LevelOptions {
                cell_size: Some(cell),
                ..Default::default()
            },
            refine: crate::refine::RefineOptions {
                levels,
                ..Default::default()
            },
            ..Default::default()
        };
        let (core, _, _) = mesh_field(field, &core_opts, &mut ()).expect("core");
        let opts = LayerOptions {
            first_height: Some(0.04),
            layers: 5,
            growth: 1.2,
            ..Default::default()
        };
        let topo = Topology::new(&core);
        let tips = crate::spike::slide_to_tips(&core, &topo, 0.04, opts.frame_walls);
        let core = tips.moved.as_ref().unwrap_or(&core);
        let step = (CORE_CONVERGED_STEP, reuse);
        insert(core, &topo, &tips, 0.04, &opts, step).expect("layers fit")
    }

    /// A later attempt on the last one's restacked mesh, judging only the
    /// quads that can have changed, gives the mesh of a new pillow judged
    /// whole, to the bit: on blobs whose stacks are compressed more than
    /// once, beside corner blocks too.
    #[test]
    fn restacked_attempts_give_the_mesh_of_new_pillows() {
        let blobs: [&[Ellipse]; 2] = [
            &[
                (174.923, 215.957, 39.342, 59.372, 1.9879),
                (227.892, 205.790, 59.195, 16.149, 0.1625),
                (256.031, 122.313, 78.620, 51.350, 2.4668),
                (127.693, 173.934, 70.241, 31.625, 1.9712),
            ],
            &[
                (200.0, 250.0, 80.0, 30.0, 0.3),
                (170.0, 220.0, 20.0, 90.0, 1.2),
                (240.0, 300.0, 50.0, 18.0, 2.4),
            ],
        ];
        let sizes = [
            [(0.6, 0), (0.8, 0), (1.2, 0)],
            [(0.6, 0), (0.45, 0), (2.0, 1)],
        ];
        let mut restacked = 0;
        for (k, ellipses) in blobs.iter().enumerate() {
            for (cell, levels) in sizes[k] {
                let a = inserted(blob(ellipses), cell, levels, Reuse::Restack);
                let b = inserted(blob(ellipses), cell, levels, Reuse::Repillow);
                let at = format!("blob {k}, {cell} m cells, {levels} levels");
                assert_eq!(a.mesh.quads, b.mesh.quads, "{at}");
                assert_eq!(a.layer, b.layer, "{at}");
                let bits = |m: &QuadMesh| -> Vec<[u64; 2]> {
                    m.points
                        .iter()
                        .map(|p| [p.x.to_bits(), p.y.to_bits()])
                        .collect()
                };
                assert_eq!(bits(&a.mesh), bits(&b.mesh), "{at}");
                let r = |l: &Layered| {
                    (
                        l.result.compressed_points,
                        l.result.unresolved_points,
                        l.result.smoother_looks,
                    )
                };
                assert_eq!(r(&a), r(&b), "{at}");
                assert_eq!(b.result.restacked_attempts, 0, "{at}");
                assert_eq!(a.result.attempts, b.result.attempts, "{at}");
                restacked += a.result.restacked_attempts;
            }
        }
        // The comparison means something only where attempts restacked.
        assert!(restacked >= 4, "{restacked} attempts restacked");
    }
}
