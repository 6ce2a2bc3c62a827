//! Boundary layers, the paper's mode (paper §Pillowing): each layer is a
//! pillow of zero thickness, given its thickness by smoothing. The wall
//! points are duplicated in place, the old quads take the duplicates, and
//! then every free point moves, step after step, a fraction `step_size` of
//! the way to the area-weighted mean of its quads' centroids, while wall
//! points slide only along the wall. A new layer quad starts with no area
//! and so no weight: its inner points are drawn into the core until its
//! area balances theirs, so the thickness grows with the number of steps
//! and the step size (paper Fig. 3). On a straight wall the fixed point of
//! the smoothing is half the first core cell.
//!
//! Three things are ours, not the paper's: the new inner points move along
//! their pillow direction first (see `thicken`), a step that would fold a
//! quad or spoil a core quad is shortened or refused, and the smoother's
//! hill climb finishes the few sheared quads at convex corners.
//!
//! Entry k of `paper_steps` is layer k counted from the wall: the layers
//! are inserted from the outermost in, so the last pillow, at the wall, is
//! the first entry's. A move is taken only if it folds no quad, so the mesh
//! never inverts; the thickness each layer reaches is measured and
//! reported, not prescribed.

use crate::layers::{first_height_of, LayerResult, Layered};
use crate::mesh::{corner_areas, with_corner, QuadMesh};
use crate::pillow::{pillow, wall_offsets};
use crate::smooth::{
    independent_classes, move_quality, pinned, relax, smoothing_target, SmoothOptions,
};
use crate::topology::{BoundaryRing, PointQuads, Topology};
use crate::ArchmeshError;
use glam::DVec2;
use rayon::prelude::*;

/// One layer of the paper's mode: smoothing steps and step size.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PaperStep {
    /// Smoothing steps after this layer's pillow.
    pub steps: u32,
    /// Fraction of the way to the smoothing target moved per step, 0–1.
    pub step_size: f64,
}

/// The thickness one layer reached (over its wall faces), metres.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PaperLayerThickness {
    pub steps: u32,
    pub step_size: f64,
    pub mean: f64,
    pub min: f64,
    pub max: f64,
}

/// Most steps one layer may take (the paper's largest is 800).
pub const MAX_STEPS: u32 = 100_000;

/// Checks the settings (errors name the key).
pub fn check(steps: &[PaperStep]) -> Result<(), ArchmeshError> {
    for (k, s) in steps.iter().enumerate() {
        let bad = |why: String| {
            Err(ArchmeshError::Option {
                key: format!("boundary_layer.paper_steps[{k}]"),
                why,
            })
        };
        if s.steps == 0 || s.steps > MAX_STEPS {
            return bad(format!("{} steps: give between 1 and {MAX_STEPS}", s.steps));
        }
        if !(s.step_size.is_finite() && s.step_size > 0.0 && s.step_size <= 1.0) {
            return bad(format!(
                "step size {} must be a fraction in (0, 1]",
                s.step_size
            ));
        }
    }
    Ok(())
}

/// Inserts the layers of `steps` (entry 0 at the wall) into a core mesh in
/// metres; `target` is the first-layer height the report compares with.
pub fn add_paper_layers(
    core: &QuadMesh,
    steps: &[PaperStep],
    target: Option<f64>,
    feature_angle_deg: f64,
) -> Result<Layered, ArchmeshError> {
    let mut mesh = core.clone();
    let mut layer = vec![0u32; mesh.quads.len()];
    let mut first_layer = Vec::new();
    let mut layered_topo: Option<Topology> = None;
    for step in steps.iter().rev() {
        let topo = Topology::new(&mesh);
        let offsets = wall_offsets(&mesh, &topo.ring);
        let zero = vec![1.0; mesh.points.len()];
        let out = pillow(&mesh, &topo.ring, &[0.0], &zero, &offsets);
        let old_quads = mesh.quads.len();
        let guide = pillow_guides(mesh.points.len(), &topo.ring, &offsets, &out.owner);
        layer = out
            .layer
            .iter()
            .enumerate()
            .map(|(q, &l)| match layer.get(q) {
                Some(&0) => 0,
                Some(&k) => k + 1,
                None => l,
            })
            .collect();
        first_layer = (old_quads..out.mesh.quads.len())
            .map(|q| (q as u32, out.wall_edge[q - old_quads]))
            .collect();
        mesh = out.mesh;
        let in_layer: Vec<bool> = layer.iter().map(|&k| k > 0).collect();
        // The steps move points only: one set of maps serves them, the
        // stuck points' opening and, after the last layer, the hill climb
        // and the check.
        let topo = Topology::new(&mesh);
        thicken(
            &mut mesh,
            &topo,
            *step,
            &guide,
            &in_layer,
            feature_angle_deg,
        );
        open_stuck(&mut mesh, &topo.around, &guide);
        layered_topo = Some(topo);
    }
    // The paper's steps leave the layer quads next to convex corners
    // sheared (the corner's own small cells give its duplicates less room
    // than their neighbours take): the smoother's hill climb on the quads
    // below its threshold, as after the core stages.
    let opts = SmoothOptions {
        iterations: 0,
        feature_angle_deg,
        ..Default::default()
    };
    let topo = layered_topo.unwrap_or_else(|| Topology::new(&mesh));
    let frozen = vec![false; mesh.points.len()];
    let relaxed = relax(&mut mesh, &topo, None, &frozen, &opts);
    if let Err(defect) = mesh.sanity_check_with(&topo) {
        return Err(ArchmeshError::Geometry(format!(
            "the paper-mode boundary layer leaves an invalid cell ({defect}); use more steps or a larger step size so every layer opens, or the direct mode (first_height or yplus)"
        )));
    }
    let per_layer = layer_thicknesses(&mesh, &layer, steps);
    let achieved = per_layer.first().map_or(0.0, |t| t.mean);
    let cells = layer.iter().filter(|&&l| l > 0).count();
    let result = LayerResult {
        layers: steps.len() as u32,
        first_height: target.unwrap_or(achieved),
        growth: per_layer
            .get(1)
            .map_or(f64::NAN, |t| t.mean / achieved.max(f64::MIN_POSITIVE)),
        total_thickness: per_layer.iter().map(|t| t.mean).sum(),
        cells,
        compressed_points: 0,
        unresolved_points: relaxed.poor_quads_left,
        paper: per_layer,
        tip_points_slid: 0,
        fan_tips: 0,
        smoother_looks: relaxed.looks,
        attempts: 1,
        restacked_attempts: 0,
    };
    Ok(Layered {
        mesh,
        layer,
        first_layer,
        result,
        maps: None,
    })
}

/// How a new duplicate may always move: along its wall point's offset (the
/// bisector of the wall normals, with the mitre length), as far as the
/// duplicates of its two wall neighbours stand from their wall points.
#[derive(Debug, Clone, Copy)]
struct Guide {
    wall: u32,
    dir: DVec2,
    mitre: f64,
    /// (duplicate, wall point) of the wall neighbours that have one.
    beside: [Option<(u32, u32)>; 2],
}

/// Per point of the pillowed mesh, the guide of the new pillow's duplicates
/// (`owner`: the pillow's wall point of each new point); None for every
/// other point.
fn pillow_guides(
    old_points: usize,
    ring: &BoundaryRing,
    offsets: &crate::pillow::WallOffsets,
    owner: &[u32],
) -> Vec<Option<Guide>> {
    // One layer: each wall point has exactly one duplicate.
    let mut dup = vec![None; old_points];
    for (k, &v) in owner.iter().enumerate() {
        dup[v as usize] = Some((old_points + k) as u32);
    }
    let mut out = vec![None; old_points + owner.len()];
    for (k, &v) in owner.iter().enumerate() {
        let Some(off) = offsets.get(v as usize) else {
            continue;
        };
        let beside = [ring.prev[v as usize], ring.next[v as usize]]
            .map(|w| dup.get(w as usize).copied().flatten().map(|d| (d, w)));
        out[old_points + k] = Some(Guide {
            wall: v,
            dir: off.dir,
            mitre: off.mitre,
            beside,
        });
    }
    out
}

/// Where a guided duplicate heads: its offset at the mean distance its
/// neighbours' duplicates have reached.
fn guided_target(mesh: &QuadMesh, g: &Guide) -> Option<DVec2> {
    let pos = |i: u32| mesh.points[i as usize];
    let reach: Vec<f64> = g
        .beside
        .iter()
        .flatten()
        .map(|&(d, w)| pos(d).distance(pos(w)))
        .collect();
    if reach.is_empty() {
        return None;
    }
    let mean = reach.iter().sum::<f64>() / reach.len() as f64;
    Some(pos(g.wall) + g.dir * (g.mitre * mean))
}

/// The smoothing steps of one layer, Gauss–Seidel by independent classes
/// (each class in parallel; the same moves whatever the thread count). The
/// new pillow's duplicates take the part of their step along the pillow
/// direction first, so the layer opens at right angles to the wall (the
/// centroid of lopsided old quads lies far along the wall, and its
/// tangential part would shear the thin new quads: 58 % of the Reichstag's
/// layer cells within 90±5° instead of 75 %); then the free step; then
/// their neighbours' reach (see [`Guide`]): at a convex corner with one old
/// quad on each side, the mean of their centroids lies across the corner,
/// inside the solid. Every other point takes the free step.
fn thicken(
    mesh: &mut QuadMesh,
    topo: &Topology,
    step: PaperStep,
    guide: &[Option<Guide>],
    in_layer: &[bool],
    feature_angle_deg: f64,
) {
    let pin = pinned(mesh, &topo.ring, feature_angle_deg);
    let walls = WallPolyline::of(mesh, &topo.ring);
    let movable: Vec<u32> = (0..mesh.points.len() as u32)
        .filter(|&v| !pin[v as usize] && movable_point(mesh, &topo.ring, v))
        .collect();
    let classes = independent_classes(mesh, &topo.around, &movable);
    for _ in 0..step.steps {
        for class in &classes {
            let moves: Vec<Option<DVec2>> = class
                .par_iter()
                .map(|&v| {
                    let target = target_of(mesh, topo, &walls, v)?;
                    let p = mesh.points[v as usize];
                    let free = Some(p + step.step_size * (target - p));
                    let (normal, beside) = match guide.get(v as usize).copied().flatten() {
                        Some(g) => {
                            let along = (target - p).dot(g.dir);
                            (
                                (along > 0.0).then(|| p + step.step_size * along * g.dir),
                                guided_target(mesh, &g).map(|t| p + step.step_size * (t - p)),
                            )
                        }
                        None => (None, None),
                    };
                    // Each way at the full step, then shorter: where the
                    // room runs out (a corner's small cells) the layer
                    // creeps on as far as it can without folding.
                    [normal, free, beside].into_iter().flatten().find_map(|to| {
                        (0..SHORTER_STEPS)
                            .map(|k| p + (to - p) * 0.5f64.powi(k))
                            .find(|&at| no_worse(mesh, &topo.around, in_layer, v, at))
                    })
                })
                .collect();
            for (&v, to) in class.iter().zip(moves) {
                if let Some(p) = to {
                    mesh.points[v as usize] = p;
                }
            }
        }
    }
}

/// A duplicate whose every step was refused (in a cusp, or between core
/// cells the steps may not worsen) still stands on its wall point and
/// leaves a layer cell of no area. It goes along its guide to where its
/// neighbours' duplicates reached, or a fraction of that, to the first
/// place where every quad around it has positive corners: a thinner layer
/// there beats an invalid cell. Points are taken in index order, so the
/// result does not depend on the thread count.
fn open_stuck(mesh: &mut QuadMesh, around: &PointQuads, guide: &[Option<Guide>]) {
    // A quad is open when its worst corner is clearly positive for its
    // size (a cell of no area reads ±1e-15 from round-off).
    let open = |p: [DVec2; 4]| {
        let size = (0..4)
            .map(|k| p[k].distance_squared(p[(k + 1) % 4]))
            .sum::<f64>();
        worst_corner(p) > 1e-9 * size
    };
    let stuck: Vec<(u32, DVec2, DVec2)> = guide
        .iter()
        .enumerate()
        .filter_map(|(v, g)| {
            let g = g.as_ref()?;
            let closed = around
                .of(v as u32)
                .iter()
                .any(|&q| !open(mesh.corners(q as usize)));
            let target = guided_target(mesh, g)?;
            closed.then(|| (v as u32, mesh.points[g.wall as usize], target))
        })
        .collect();
    if stuck.is_empty() {
        return;
    }
    // Neighbouring stuck points share cells, so they move together: the
    // same share of their way, halved until every cell around them opens.
    let before: Vec<DVec2> = stuck
        .iter()
        .map(|&(v, _, _)| mesh.points[v as usize])
        .collect();
    for k in 0..8 {
        for &(v, wall, target) in &stuck {
            mesh.points[v as usize] = wall + (target - wall) * 0.5f64.powi(k);
        }
        let all_open = stuck
            .iter()
            .all(|&(v, _, _)| around.of(v).iter().all(|&q| open(mesh.corners(q as usize))));
        if all_open {
            return;
        }
    }
    for (&(v, _, _), p) in stuck.iter().zip(before) {
        mesh.points[v as usize] = p;
    }
}

/// Interior points move; wall points slide along the wall; frame points
/// along their side (not the frame's corners).
fn movable_point(mesh: &QuadMesh, ring: &BoundaryRing, v: u32) -> bool {
    let tag = mesh.tags[v as usize];
    !ring.is_boundary(v) || tag.frame.count_ones() <= 1
}

/// Where v's smoothing step heads: the smoother's target (the
/// area-weighted mean of its quads' centroids inside, the midpoint of its
/// neighbours along the frame or the wall's tangent on the boundary), with
/// a wall point put back on the wall as it was before the steps.
fn target_of(mesh: &QuadMesh, topo: &Topology, walls: &WallPolyline, v: u32) -> Option<DVec2> {
    let target = smoothing_target(mesh, &topo.ring, &topo.around, None, v)?;
    let on_wall = topo.ring.is_boundary(v) && mesh.tags[v as usize].frame == 0;
    if on_wall {
        walls.onto(v, target)
    } else {
        Some(target)
    }
}

/// True if v at `to` folds no quad around it (the zero-area quads of a new
/// pillow may open, nothing may fold) and does not take the worst of its
/// core quads below `KEEP_QUALITY` unless it was lower already: the
/// paper's smoothing runs over the whole mesh for hundreds of steps, and
/// unguarded it would flatten the core cells at concave corners. Layer
/// quads are only kept from folding: they open from nothing, thin and
/// sheared at first.
fn no_worse(mesh: &QuadMesh, around: &PointQuads, in_layer: &[bool], v: u32, to: DVec2) -> bool {
    let (mut core_before, mut core_after) = (f64::INFINITY, f64::INFINITY);
    for &q in around.of(v) {
        let before = mesh.corners(q as usize);
        let (fold_before, quality_before) = (worst_corner(before), move_quality(before));
        let k = mesh.quads[q as usize]
            .iter()
            .position(|&w| w == v)
            .unwrap_or(0);
        let p = with_corner(&before, k, to);
        let fold_after = worst_corner(p);
        // Round-off: a wall point sliding beside a duplicate that has not
        // moved yet reads −1e-13 on a pillow quad of no area, which is not
        // a fold.
        let noise = 1e-9
            * (0..4)
                .map(|k| p[k].distance_squared(p[(k + 1) % 4]))
                .sum::<f64>();
        if fold_after <= 0.0 && fold_after < fold_before.min(0.0) - noise {
            return false;
        }
        if !in_layer[q as usize] {
            core_before = core_before.min(quality_before);
            core_after = core_after.min(move_quality(p));
        }
    }
    core_after >= core_before.min(KEEP_QUALITY)
}

/// Halvings tried when a step is refused.
const SHORTER_STEPS: i32 = 4;

/// The paper's steps may not take a quad's worst corner sine below this
/// (unless it was lower already).
const KEEP_QUALITY: f64 = 0.5;

/// The smallest corner cross product: 0 for a pillow quad of no area yet,
/// negative for a folded one.
fn worst_corner(p: [DVec2; 4]) -> f64 {
    corner_areas(p).into_iter().fold(f64::INFINITY, f64::min)
}

/// The wall as it was before the steps: wall points slide along it.
struct WallPolyline {
    /// Per wall point, its two wall segments (None off the wall).
    segments: Vec<Option<[DVec2; 3]>>,
}

impl WallPolyline {
    fn of(mesh: &QuadMesh, ring: &BoundaryRing) -> Self {
        let segments = (0..mesh.points.len() as u32)
            .map(|v| {
                let on_wall = ring.is_boundary(v) && mesh.tags[v as usize].frame == 0;
                on_wall.then(|| {
                    let pos = |i: u32| mesh.points[i as usize];
                    [
                        pos(ring.prev[v as usize]),
                        pos(v),
                        pos(ring.next[v as usize]),
                    ]
                })
            })
            .collect();
        WallPolyline { segments }
    }

    /// The point of v's two original wall segments closest to `p`.
    fn onto(&self, v: u32, p: DVec2) -> Option<DVec2> {
        let [a, b, c] = self.segments[v as usize]?;
        let near = |s: DVec2, e: DVec2| {
            let d = e - s;
            let t = ((p - s).dot(d) / d.length_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
            s + d * t
        };
        let (x, y) = (near(a, b), near(b, c));
        Some(if x.distance_squared(p) <= y.distance_squared(p) {
            x
        } else {
            y
        })
    }
}

/// Thickness of each layer over its wall faces, layer 1 (at the wall) first.
fn layer_thicknesses(
    mesh: &QuadMesh,
    layer: &[u32],
    steps: &[PaperStep],
) -> Vec<PaperLayerThickness> {
    steps
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let heights: Vec<f64> = (0..layer.len())
                .filter(|&q| layer[q] == k as u32 + 1)
                .map(|q| {
                    let c = mesh.quads[q];
                    first_height_of(mesh, q as u32, [c[0], c[1]])
                })
                .collect();
            let stats = crate::quality::stats_of(&heights);
            PaperLayerThickness {
                steps: s.steps,
                step_size: s.step_size,
                mean: stats.avg,
                min: stats.min,
                max: stats.max,
            }
        })
        .collect()
}
