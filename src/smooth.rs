//! Stage 5 — projection onto the isocontour, one clean-up pillow layer, and
//! smoothing that never inverts an element.
//!
//! Projection (paper §Projection) moves each wall point onto F = α along
//! the average of the normals of its two wall edges (for a point inserted
//! on a straight edge that is the edge's own normal). Sharp corners, where
//! the wall turns by more than `feature_angle_deg`, stay where the QEF put
//! them. Boundary smoothing moves a wall point towards the midpoint of its
//! two neighbours along the tangent and projects it back; frame points
//! slide along the frame. Interior points move towards the area-weighted
//! mean of the centroids of their quads (the paper's smoothing). Every move
//! is checked: it is shortened, then rejected, if it would lower the worst
//! scaled Jacobian of the quads around the point below both its old value
//! and `accept_quality`.

use crate::field::Field;
use crate::mesh::{corner_areas, corner_areas_of, edge_vectors, QuadMesh};
use crate::pillow::{is_wall_edge, left_normal, pillow, restack, wall_offsets};
use crate::star::Star;
use crate::star_table::StarTable;
use crate::topology::{BoundaryRing, PointQuads, Topology};
use crate::wall_spacing::{count_of, spread_bunched_corners, Spread};
use glam::DVec2;
use rayon::prelude::*;

/// Options of stage 5.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SmoothOptions {
    /// Project wall points onto the isocontour. Default true.
    pub project: bool,
    /// Insert one pillow layer at the walls so that no quad keeps two edges
    /// on a wall. Default true.
    pub cleanup_layer: bool,
    /// Height of that layer as a fraction of the local wall edge length. Default 0.4.
    pub cleanup_fraction: f64,
    /// The clean-up layer halves itself under the quads it inverts, except
    /// those reflex at a point of a smooth wall before it (see
    /// `reflex_at_smooth_wall`); with this set, not under any quad that was
    /// inverted before it (also the dual quad at a convex corner's vertex,
    /// reflex there by construction), so that the layer keeps giving that
    /// corner room. The pipeline tries each grid both ways (grids of 3 px
    /// and finer with this set first). Default false.
    pub cleanup_keeps_corner_room: bool,
    /// Spread hooks (see `wall_spacing`), and let the clean-up layer keep
    /// its height over quads reflex at a point of a smooth wall (see
    /// `reflex_at_smooth_wall`). Off, with `spread_chamfers` off too, the
    /// untangling is as it was before these repairs; a run falls back to
    /// that when the boundary layers fail on a repaired core. Default true.
    pub corner_repairs: bool,
    /// Spread chamfered corners' bunched wall points along their walls
    /// before the clean-up layer (hooks are always spread; see
    /// `wall_spacing`). The pipeline tries each grid with it first, then
    /// without. Default true.
    pub spread_chamfers: bool,
    /// Smoothing sweeps of the untangling, before refinement (its quads
    /// must all be convex before the templates split them). Default 10.
    pub iterations: u32,
    /// Smoothing sweeps after refinement. Default 6: over 65 runs of both
    /// cases, the skyline, a domed block and pixel blocks at many cell
    /// sizes, 6 sweeps left the worst scaled Jacobians as 10 did (worst
    /// 0.299 and 0.278 against 0.250 and 0.261; single runs moved either way
    /// by up to 0.1, the swing of any change of the core), in 40 % less time (a
    /// 3.5M-quad skyline: 2.0 → 1.2 s). The paper's layer mode keeps 10
    /// (see `settings`).
    pub refined_iterations: u32,
    /// A point whose smoothing step is shorter than this fraction of its
    /// distance to the nearest point of its quads stays where it is: it has
    /// converged. Late sweeps are mostly such steps, and each one that moves
    /// makes the points around it look again. Default 0: every step is
    /// taken. The core's own smoothing keeps 0: its result feeds the
    /// paper-mode layers, whose worst cells swing with the smallest change
    /// of the core (a tolerance of 0.003 moved their worst skew by 7°).
    pub converged_step: f64,
    /// Wall points turning by more than this (degrees) are sharp corners and
    /// never move. Default 30°.
    pub feature_angle_deg: f64,
    /// A move may lower the local worst scaled Jacobian only while it stays
    /// above this. Default 0.7.
    pub accept_quality: f64,
    /// Quads whose scaled Jacobian stays below this after smoothing get
    /// their interior points optimised directly. Default 0.6.
    pub optimise_below: f64,
}

impl Default for SmoothOptions {
    fn default() -> Self {
        SmoothOptions {
            project: true,
            cleanup_layer: true,
            cleanup_fraction: 0.4,
            cleanup_keeps_corner_room: false,
            corner_repairs: true,
            spread_chamfers: true,
            iterations: 10,
            refined_iterations: 6,
            converged_step: 0.0,
            feature_angle_deg: 30.0,
            accept_quality: 0.7,
            optimise_below: 0.6,
        }
    }
}

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct SmoothResult {
    pub projected: usize,
    pub sharp_corners: usize,
    pub moves_accepted: usize,
    pub moves_rejected: usize,
    /// Points looked at in the smoothing sweeps (see [`RelaxStats::looks`]).
    pub looks: usize,
    /// Quads still below `optimise_below` after the bounded optimisation:
    /// the smoothing did not converge there (0 when it did).
    pub poor_quads_left: usize,
    /// Wall points moved out of bunches at corners (see `wall_spacing`);
    /// none after refinement.
    #[serde(flatten)]
    pub spread: Spread,
    /// The centres (mesh units) of the quads inverted before the clean-up
    /// layer that only `cleanup_keeps_corner_room` spares (the dual quads
    /// at convex corners' vertices): keeping the layer whole there or not
    /// changes the mesh near these points only, and with none it changes
    /// nothing. The report gives their count.
    #[serde(rename = "corner_quads_inverted", serialize_with = "count_of")]
    pub corner_sites: Vec<DVec2>,
    /// Quads reflex at a point of a smooth wall that the clean-up layer
    /// kept its height over (see `reflex_at_smooth_wall`).
    pub smooth_reflex_spared: usize,
    /// Quads nearly straight at a wall point that the clean-up layer kept
    /// its height over (see `straight_at_wall`).
    pub straight_corners_spared: usize,
}

/// Right after dual contouring: projection, the clean-up layer and a first
/// smoothing, so that every quad is convex before the templates split it.
/// Also hands back the maps of the mesh it returns.
pub fn untangle(
    mesh: QuadMesh,
    field: &Field,
    opts: &SmoothOptions,
) -> (QuadMesh, SmoothResult, Topology) {
    project_and_relax(mesh, field, opts, opts.cleanup_layer, None)
}

/// After refinement: projection onto the contour, then
/// `refined_iterations` smoothing sweeps (mesh in pixel units). Also hands
/// back the maps of the mesh's quads (smoothing moves points only), for
/// the checks that follow. `known`: the maps of
/// these very quads when the caller has them (no refinement since the
/// untangling), so they are not built again.
pub fn smooth(
    mesh: QuadMesh,
    field: &Field,
    opts: &SmoothOptions,
    known: Option<Topology>,
) -> (QuadMesh, SmoothResult, Topology) {
    let opts = SmoothOptions {
        iterations: opts.refined_iterations,
        ..opts.clone()
    };
    project_and_relax(mesh, field, &opts, false, known)
}

/// Projection, an optional clean-up layer, then smoothing. The adjacency is
/// built once per connectivity: projection moves points only. The
/// untangling (`cleanup`) finds its rings from the boundary tags: no check
/// reads its maps' edge scan (refinement follows, or, without it, the check
/// after smoothing scans again), so the full scan would only be repeated.
fn project_and_relax(
    mut mesh: QuadMesh,
    field: &Field,
    opts: &SmoothOptions,
    cleanup: bool,
    known: Option<Topology>,
) -> (QuadMesh, SmoothResult, Topology) {
    let maps = |mesh: &QuadMesh| {
        if cleanup {
            Topology::from_tags(mesh)
        } else {
            Topology::new(mesh)
        }
    };
    let mut topo = known.unwrap_or_else(|| maps(&mesh));
    let projected = if opts.project {
        project_walls(&mut mesh, &topo, field, opts.feature_angle_deg)
    } else {
        0
    };
    let mut spread = Spread::default();
    let mut corner_sites = Vec::new();
    let (mut smooth_reflex_spared, mut straight_corners_spared) = (0, 0);
    let mut floor = None;
    if cleanup {
        spread = spread_bunched_corners(&mut mesh, &topo, field, opts);
        let layer = cleanup_layer(&mesh, &topo.ring, opts);
        let first_layer_point = mesh.points.len();
        mesh = layer.mesh;
        floor = Some(HeightFloor::new(&mesh, first_layer_point, layer.owner));
        corner_sites = layer.corner_sites;
        smooth_reflex_spared = layer.smooth_reflex_spared;
        straight_corners_spared = layer.straight_corners_spared;
        topo = maps(&mesh);
    }
    let frozen = vec![false; mesh.points.len()];
    let s = relax_kept(&mut mesh, &topo, Some(field), &frozen, floor.as_ref(), opts);
    (
        mesh,
        SmoothResult {
            projected,
            spread,
            corner_sites,
            smooth_reflex_spared,
            straight_corners_spared,
            ..s.into()
        },
        topo,
    )
}

impl SmoothResult {
    /// The untangling repaired a corner: spread a hook or a chamfer, or
    /// kept the clean-up layer's height over a quad reflex on a smooth wall
    /// or nearly straight at a wall point.
    pub fn repaired(&self) -> bool {
        self.spread.hook_points
            + self.spread.chamfer_points
            + self.smooth_reflex_spared
            + self.straight_corners_spared
            > 0
    }
}

impl From<RelaxStats> for SmoothResult {
    fn from(s: RelaxStats) -> Self {
        SmoothResult {
            projected: 0,
            sharp_corners: s.sharp_corners,
            moves_accepted: s.moves_accepted,
            moves_rejected: s.moves_rejected,
            looks: s.looks,
            poor_quads_left: s.poor_quads_left,
            spread: Spread::default(),
            corner_sites: Vec::new(),
            smooth_reflex_spared: 0,
            straight_corners_spared: 0,
        }
    }
}

/// Wall points that must not move: sharp corners and wall feet.
pub(crate) fn pinned(mesh: &QuadMesh, ring: &BoundaryRing, feature_deg: f64) -> Vec<bool> {
    (0..mesh.points.len() as u32)
        .into_par_iter()
        .map(|v| is_pinned(mesh, ring, feature_deg, v))
        .collect()
}

/// Whether v must not move (see [`pinned`]).
fn is_pinned(mesh: &QuadMesh, ring: &BoundaryRing, feature_deg: f64, v: u32) -> bool {
    let t = mesh.tags[v as usize];
    if t.is_fixed_corner() {
        return true;
    }
    ring.is_boundary(v) && t.wall && crate::topology::turn_deg(mesh, ring, v) > feature_deg
}

/// A projection may lower the local worst scaled Jacobian only while it
/// stays above this.
const PROJECTION_QUALITY: f64 = 0.35;

/// A sharp wall point (pinned: its wall turns past the feature angle) at a
/// solid's convex corner is projected too when the contour lies farther
/// from it than this share of its shorter wall edge. At a pixel-aligned
/// corner the QEF meets the tangents of the bilinear field, whose contour
/// rounds the corner by up to 0.29 px, so it puts the corner off that
/// contour, while its neighbours are projected onto it: on 2 and 2.8 px
/// grids (refined to 0.5–0.7 px wall edges) the corner stood out as a
/// spike, and the layers wrapped round it had faces `checkMesh` finds
/// highly skew (5.2–6.3 against its limit of 4) on every one of 16 random
/// skylines. On coarser grids the wall edges are longer and the same
/// offset a smaller share: most corners stay where the QEF put them. (At a
/// fifth of the edge half of the 16 still failed; a twentieth compressed
/// more first layers on 4 px grids.) Concave corners stay: the layers meet
/// there in a corner block of square cells, which a rounded corner loses.
const SHARP_OFF_CONTOUR_SHARE: f64 = 0.1;

/// A wall point looks this far (pixels) for the contour at least, however
/// short its wall edges. A pixel corner's bilinear contour is rounded: it
/// leaves the pixel boundaries half a pixel before the corner and passes
/// 0.29 px from it (at α = 128). Where the wall edges are shorter than
/// that (1.6 and 2.4 px grids, refined to 0.18 and 0.27 px), the searches,
/// half the edges long, stopped short of the rounding for the corner or a
/// point beside it while others reached it, and the notch or spike left
/// had layers whose faces `checkMesh` finds highly skew (4.1–5.3 on 66 of
/// 104 random skylines at those sizes).
const ROUNDING_REACH: f64 = 0.75;

fn project_walls(mesh: &mut QuadMesh, topo: &Topology, field: &Field, feature_deg: f64) -> usize {
    let (ring, around) = (&topo.ring, &topo.around);
    let pin = pinned(mesh, ring, feature_deg);
    let mut moved = 0;
    for v in 0..mesh.points.len() as u32 {
        let (p, w) = (ring.prev[v as usize], ring.next[v as usize]);
        let tag = mesh.tags[v as usize];
        if tag.is_fixed_corner() || !ring.is_boundary(v) || !tag.wall {
            continue;
        }
        if !is_wall_edge(&mesh.tags, p, v) || !is_wall_edge(&mesh.tags, v, w) {
            continue;
        }
        let pos = |i: u32| mesh.points[i as usize];
        let n = (left_normal(pos(p), pos(v)) + left_normal(pos(v), pos(w))).normalize_or_zero();
        let (to_p, to_w) = (pos(v).distance(pos(p)), pos(v).distance(pos(w)));
        // Fluid on the left of the boundary: a right turn is a solid's
        // convex corner. Sharp concave corners stay, so are not searched.
        let sharp = pin[v as usize];
        if sharp && (pos(v) - pos(p)).perp_dot(pos(w) - pos(v)) >= 0.0 {
            continue;
        }
        let reach = (0.5 * (to_p + to_w)).max(ROUNDING_REACH);
        let Some(target) = contour_along(field, pos(v), n, reach) else {
            continue;
        };
        if sharp && target.distance(pos(v)) < SHARP_OFF_CONTOUR_SHARE * to_p.min(to_w) {
            continue;
        }
        if try_move(mesh, around, v, target, PROJECTION_QUALITY) {
            moved += 1;
        }
    }
    moved
}

/// The point where F = α on the line p + s·n, |s| ≤ reach, nearest to p.
pub fn contour_along(field: &Field, p: DVec2, n: DVec2, reach: f64) -> Option<DVec2> {
    let f0 = field.sample(p);
    if f0.abs() < 1e-4 || n == DVec2::ZERO {
        return None;
    }
    // F grows into the fluid (along +n); go uphill from solid, downhill from fluid.
    let dir = if f0 < 0.0 { n } else { -n };
    let steps = 16;
    let mut prev = p;
    for s in 1..=steps {
        let q = p + dir * (reach * s as f64 / steps as f64);
        if (field.sample(q) >= 0.0) != (f0 >= 0.0) {
            return Some(field.crossing(prev, q));
        }
        prev = q;
    }
    None
}

fn cleanup_layer(mesh: &QuadMesh, ring: &BoundaryRing, opts: &SmoothOptions) -> CleanupLayer {
    let fraction = opts.cleanup_fraction;
    let offsets = wall_offsets(mesh, ring);
    let mut scale: Vec<f64> = (0..mesh.points.len())
        .into_par_iter()
        .map(|v| {
            let (p, w) = (ring.prev[v], ring.next[v]);
            if p == u32::MAX {
                return 0.0;
            }
            // The longer edge: a QEF corner often has one very short wall
            // edge, and the mean would pinch the layer to a sliver there.
            let q = mesh.points[v];
            q.distance(mesh.points[p as usize])
                .max(q.distance(mesh.points[w as usize]))
        })
        .collect();
    // Halve the layer where it would invert an old quad; after the last try
    // the smoothing that follows untangles what is left.
    const TRIES: usize = 7;
    // Quads that the layer leaves to the smoothing instead of halving under
    // them. Always those reflex at a point of a smooth wall (see
    // `reflex_at_smooth_wall`) and those nearly straight at a wall point
    // (see `straight_at_wall`), which the layer inverts at any useful
    // height. With
    // `cleanup_keeps_corner_room`, also the one quad around a convex
    // corner's vertex, with its reflex angle there: halving the layer under
    // it would only shrink the two layer quads that give the corner its
    // room. Without it (the first try: better quality where it works), the
    // layer halves under that quad.
    let straight_cos = STRAIGHT_CORNER_DEG.to_radians().cos();
    let kinds: Vec<Spare> = (0..mesh.quads.len())
        .into_par_iter()
        .map(|q| {
            let areas = corner_areas(mesh.corners(q));
            if opts.corner_repairs
                && reflex_at_smooth_wall(mesh, ring, q, &areas, opts.feature_angle_deg)
            {
                Spare::SmoothReflex
            } else if areas.iter().any(|a| *a <= 0.0) {
                Spare::CornerReflex
            } else if opts.corner_repairs && straight_at_wall(mesh, q, straight_cos) {
                Spare::Straight
            } else {
                Spare::No
            }
        })
        .collect();
    let count = |kind: Spare| kinds.par_iter().filter(|&&k| k == kind).count();
    let (smooth_reflex_spared, straight_corners_spared) =
        (count(Spare::SmoothReflex), count(Spare::Straight));
    let corner_sites: Vec<DVec2> = (0..mesh.quads.len())
        .filter(|&q| kinds[q] == Spare::CornerReflex)
        .map(|q| mesh.corners(q).iter().sum::<DVec2>() / 4.0)
        .collect();
    let spared = |q: usize| match kinds.get(q) {
        Some(Spare::SmoothReflex | Spare::Straight) => true,
        Some(Spare::CornerReflex) => opts.cleanup_keeps_corner_room,
        _ => false,
    };
    let mut out = pillow(mesh, ring, &[fraction], &scale, &offsets);
    // Only the quads the layer touches can change from try to try: the old
    // quads at wall points and the layer's own.
    let old = mesh.quads.len();
    let touched: Vec<usize> = (0..old)
        .into_par_iter()
        .filter(|&q| mesh.quads[q].iter().any(|&v| offsets.is_wall(v as usize)))
        .chain((old..out.mesh.quads.len()).into_par_iter())
        .collect();
    for _ in 1..TRIES {
        let bad: Vec<usize> = touched
            .par_iter()
            .copied()
            .filter(|&q| is_inverted(&out.mesh, q))
            .filter(|&q| !spared(q))
            .collect();
        if bad.is_empty() {
            break;
        }
        // Old quads keep their index in the pillowed mesh; the layer quads
        // follow, one per wall edge, and invert in narrow fluid wedges where
        // the offsets of both sides cross.
        for q in bad {
            let points: &[u32] = if q < old {
                &mesh.quads[q]
            } else {
                &out.wall_edge[q - old]
            };
            for &v in points {
                scale[v as usize] *= 0.5;
            }
        }
        if !restack(&mut out, mesh, ring, &[fraction], &scale, &offsets) {
            out = pillow(mesh, ring, &[fraction], &scale, &offsets);
        }
    }
    CleanupLayer {
        mesh: out.mesh,
        owner: out.owner,
        corner_sites,
        smooth_reflex_spared,
        straight_corners_spared,
    }
}

/// The mesh with its clean-up layer, and the centres of the quads
/// inverted before it at convex corners (see `SmoothResult::corner_sites`).
struct CleanupLayer {
    mesh: QuadMesh,
    /// The wall point each new point stands on (pillow's `owner`).
    owner: Vec<u32>,
    corner_sites: Vec<DVec2>,
    smooth_reflex_spared: usize,
    straight_corners_spared: usize,
}

/// Share of its height at insertion below which the hill climb may not
/// lower a clean-up layer point (unless it already stands lower). The
/// climb serves the worst quad around a point and reads corner sines,
/// which a flat but square-cornered layer quad keeps: left free, it
/// lowered the layer over a 7 m roof (a skyline on 3.3 m cells, 1 m
/// pixels) from 0.48 to 0.023 px, and the templates split that sliver into
/// core cells a 1,700th of a starting cell high (a 320th with the floor).
/// While stacks were compressed up front to fit the first core cell, the
/// boundary layer there had 3 % of its first height and `checkMesh`
/// failed (aspect ratio 1,913; 5 of 404 random skylines failed, none with
/// the floor). Three quarters moved the Reichstag's paper-mode layers'
/// worst corner cell from 0.47 to 0.39 (those cells swing with any change
/// of the core); a half moved it to 0.60.
const LAYER_HEIGHT_FLOOR: f64 = 0.5;

/// The clean-up layer's points, their wall points and heights at
/// insertion, for the hill climb's floor ([`LAYER_HEIGHT_FLOOR`]).
struct HeightFloor {
    /// Index of the first layer point; the points before are the old mesh's.
    first: usize,
    /// Per layer point: its wall point.
    owner: Vec<u32>,
    /// Per layer point: the unit direction from its wall point at
    /// insertion, and the least height along it the climb may leave.
    keep: Vec<(DVec2, f64)>,
}

impl HeightFloor {
    fn new(mesh: &QuadMesh, first: usize, owner: Vec<u32>) -> Self {
        let keep = owner
            .par_iter()
            .enumerate()
            .map(|(i, &w)| {
                let off = mesh.points[first + i] - mesh.points[w as usize];
                let height = off.length();
                let dir = if height > 0.0 {
                    off / height
                } else {
                    DVec2::ZERO
                };
                (dir, LAYER_HEIGHT_FLOOR * height)
            })
            .collect();
        HeightFloor { first, owner, keep }
    }

    /// For a layer point v: which positions keep its height at or above
    /// the floor, or at or above where it stands if that is lower.
    fn of(&self, mesh: &QuadMesh, v: u32) -> Option<impl Fn(DVec2) -> bool> {
        let i = (v as usize).checked_sub(self.first)?;
        let foot = mesh.points[self.owner[i] as usize];
        let (dir, least) = self.keep[i];
        let least = least.min((mesh.points[v as usize] - foot).dot(dir));
        Some(move |p: DVec2| (p - foot).dot(dir) >= least)
    }
}

/// Why the clean-up layer may keep its height over an old quad it inverts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Spare {
    No,
    /// Reflex at a point of a smooth wall (`reflex_at_smooth_wall`): spared.
    SmoothReflex,
    /// Reflex elsewhere before the layer (a convex corner's vertex):
    /// spared with `cleanup_keeps_corner_room` only.
    CornerReflex,
    /// Nearly straight at a wall point (`straight_at_wall`): spared.
    Straight,
}

/// A quad's corner at a wall point wider than this (degrees) is nearly
/// straight (see `straight_at_wall`).
const STRAIGHT_CORNER_DEG: f64 = 160.0;

/// True if quad q, convex, has a corner wider than `STRAIGHT_CORNER_DEG`
/// (`straight_cos` is its cosine) at a wall point: the dual quad beside a
/// chamfered convex corner, whose wall point lies almost on the line of
/// its two neighbours. The layer's offset there turns that corner reflex
/// unless it is a small share of the layer's height, so halving pinched
/// the layer to a sliver (1/32 of its height beside a skyline roof's corner
/// on 4 px cells), the templates split the sliver into rows 2 mm high under
/// 1 m cells, and the boundary layer had to be compressed to 4 % of its
/// height over the whole roof (aspect ratio 1,446: `checkMesh` failed).
/// The quad's other two points are free, and the smoothing opens the
/// corner instead. (At 170° the roof kept a layer 1/9 of its height; at
/// 160° every wall point of the benchmark's meshes keeps its first layer
/// within 5 % of the target, where the sliver was the cause.)
fn straight_at_wall(mesh: &QuadMesh, q: usize, straight_cos: f64) -> bool {
    let p = mesh.corners(q);
    mesh.quads[q].iter().enumerate().any(|(k, &v)| {
        let next = p[(k + 1) % 4] - p[k];
        let prev = p[(k + 3) % 4] - p[k];
        let wide = next.dot(prev) < straight_cos * next.length() * prev.length();
        mesh.tags[v as usize].wall && next.perp_dot(prev) > 0.0 && wide
    })
}

/// True if quad q has a corner of area ≤ 0 at a wall point whose wall turns
/// by less than `feature_deg`: a dual quad on three points of a convex
/// curved wall (the Reichstag's dome), reflex at the middle one. The
/// layer's offsets keep that corner reflex at any height, so halving the
/// layer under the quad cannot mend it; it only pinches the layer to a
/// sliver, and the templates split a sliver into a fan that no smoothing
/// opens (the dome at 0.8 m cells: worst scaled Jacobian 0.09 in the core).
/// `areas`: quad q's corner areas (the caller has them).
fn reflex_at_smooth_wall(
    mesh: &QuadMesh,
    ring: &BoundaryRing,
    q: usize,
    areas: &[f64; 4],
    feature_deg: f64,
) -> bool {
    mesh.quads[q].iter().zip(areas).any(|(&v, &area)| {
        area <= 0.0
            && ring.is_boundary(v)
            && mesh.tags[v as usize].wall
            && crate::topology::turn_deg(mesh, ring, v) < feature_deg
    })
}

fn is_inverted(mesh: &QuadMesh, q: usize) -> bool {
    corner_areas(mesh.corners(q)).iter().any(|a| *a <= 0.0)
}

/// The worst corner sine, capped by 100 times the shortest-to-longest edge
/// ratio. Corner sines alone are blind to a point sliding onto its
/// neighbour: the vanishing edge keeps its direction, so the sines stay
/// fine while the quad collapses to a line (seen at the Reichstag's
/// portico corner, area 5e-9 m²). The cap only bites below a ratio of 0.01,
/// so thin but square-cornered cells next to a boundary layer stay good.
#[inline]
pub fn move_quality(p: [DVec2; 4]) -> f64 {
    // Edge k runs from corner k to k+1; its length serves the edge ratio
    // and the sines of both corners it touches (one square root each).
    let edges = edge_lengths(&p);
    let longest = edges.iter().copied().fold(0.0, f64::max);
    let shortest = edges.iter().copied().fold(f64::INFINITY, f64::min);
    let ratio = if longest > 0.0 {
        shortest / longest
    } else {
        0.0
    };
    corner_sines_min(&corner_areas(p), &edges).min(100.0 * ratio)
}

/// Relative margin of [`surely_reaches`]: far above the few roundings that
/// part its products of squares from `move_quality`'s quotients of square
/// roots (each below 1e-16), far below any difference a sweep cares about.
const SURE_MARGIN: f64 = 1e-12;

/// The range in which [`surely_reaches`] answers; outside it, everything
/// is left to `move_quality`. Squared edge products below `SURE_TINY` (a
/// square root that could underflow), squared edges above `SURE_HUGE` (a
/// squared area or edge product that could overflow) and floors below
/// `SURE_FLOOR_MIN` (floor² times a small product could underflow to
/// zero and let a flat quad through). Inside it every product and square
/// is a normal number, so each carries only its rounding.
const SURE_TINY: f64 = 1e-280;
const SURE_HUGE: f64 = 1e150;
const SURE_FLOOR_MIN: f64 = 1e-3;

/// True only if `move_quality(p) >= floor`, decided without a square root
/// or a division: each corner's area² against floor² times the product of
/// its squared edges, and the squared edge ratio against the cap. False
/// when unsure: within [`SURE_MARGIN`] of the floor, outside the range of
/// [`SURE_TINY`] (a vanishing edge, a floor under 0.001, coordinates
/// near 1e75 or beyond), a NaN. The areas are `corner_areas`' own, so where
/// this says true the quotients say so too, and callers that measure the
/// unsure quads only make every decision `move_quality` would. Most looks
/// of a sweep end in a move whose quads all clear the floor: they take no
/// square root at all.
#[inline]
pub(crate) fn surely_reaches(p: &[DVec2; 4], floor: f64) -> bool {
    let t = SureTerms::of(p);
    let f2 = floor * floor * (1.0 + SURE_MARGIN);
    // Every test is made, and combined with `&`, not `&&`: no branch.
    let corner_clears =
        |k: usize| (t.areas[k] > 0.0) & (t.areas[k] * t.areas[k] >= f2 * t.corner_sq[k]);
    let (longest, shortest) = t.longest_and_shortest();
    // 100 · shortest / longest ≥ floor, squared.
    let ratio_clears = 1e4 * shortest >= f2 * longest;
    (floor >= SURE_FLOOR_MIN)
        & t.in_range()
        & corner_clears(0)
        & corner_clears(1)
        & corner_clears(2)
        & corner_clears(3)
        & ratio_clears
}

/// True only if `move_quality(p) < floor` (so the quality is no NaN),
/// decided as [`surely_reaches`] decides its side: a corner whose area is
/// not positive, or whose area² is below floor² times the product of its
/// squared edges, by [`SURE_MARGIN`]; false when unsure and outside the
/// same range. The hill climb's trials are mostly refused by one quad (see
/// `Star::quality_above`), and this refuses them without a square root or
/// a division.
#[inline]
pub(crate) fn surely_below(p: &[DVec2; 4], floor: f64) -> bool {
    let t = SureTerms::of(p);
    let f2 = floor * floor * (1.0 - SURE_MARGIN);
    let corner_below =
        |k: usize| (t.areas[k] <= 0.0) | (t.areas[k] * t.areas[k] < f2 * t.corner_sq[k]);
    (floor >= SURE_FLOOR_MIN)
        & t.in_range()
        & (corner_below(0) | corner_below(1) | corner_below(2) | corner_below(3))
}

/// What both sure bounds compare, from the four edge vectors, which serve
/// both the squares and the areas (|P_k − P_{k+1}|² is |L_k|² to the bit:
/// negation is exact). The areas are `corner_areas`' own.
struct SureTerms {
    /// Squared length of edge k → k + 1.
    sq: [f64; 4],
    /// Signed area of corner k.
    areas: [f64; 4],
    /// Product of the squared edges that meet at corner k.
    corner_sq: [f64; 4],
}

impl SureTerms {
    #[inline]
    fn of(p: &[DVec2; 4]) -> Self {
        let l = edge_vectors(p);
        let sq = l.map(|e| e.length_squared());
        SureTerms {
            sq,
            areas: corner_areas_of(&l),
            corner_sq: [sq[3] * sq[0], sq[0] * sq[1], sq[1] * sq[2], sq[2] * sq[3]],
        }
    }

    /// The longest and shortest squared edges, by plain comparisons, not
    /// the NaN-aware `max` and `min`: a NaN square makes its corners'
    /// products NaN, which [`SureTerms::in_range`] refuses whatever these
    /// two hold.
    #[inline]
    fn longest_and_shortest(&self) -> (f64, f64) {
        let sq = &self.sq;
        let larger = |a: f64, b: f64| if a > b { a } else { b };
        let smaller = |a: f64, b: f64| if a < b { a } else { b };
        (
            larger(larger(sq[0], sq[1]), larger(sq[2], sq[3])),
            smaller(smaller(sq[0], sq[1]), smaller(sq[2], sq[3])),
        )
    }

    /// Inside the range where the bounds answer: every corner's product at
    /// least [`SURE_TINY`] (false for a NaN) and every square at most
    /// [`SURE_HUGE`]. There every square, product and area is a finite
    /// normal number carrying only its rounding, and so is the quality.
    #[inline]
    fn in_range(&self) -> bool {
        let c = &self.corner_sq;
        (c[0] >= SURE_TINY)
            & (c[1] >= SURE_TINY)
            & (c[2] >= SURE_TINY)
            & (c[3] >= SURE_TINY)
            & (self.longest_and_shortest().0 <= SURE_HUGE)
    }
}

/// Lengths of the edges k → k + 1 (spelt out: the array `map` did not
/// inline in the smoother's inner loop).
#[inline]
pub(crate) fn edge_lengths(p: &[DVec2; 4]) -> [f64; 4] {
    [
        p[0].distance(p[1]),
        p[1].distance(p[2]),
        p[2].distance(p[3]),
        p[3].distance(p[0]),
    ]
}

pub fn min_corner_sine(p: [DVec2; 4]) -> f64 {
    let edges = edge_lengths(&p);
    corner_sines_min(&corner_areas(p), &edges)
}

/// The smallest of area_k / (|edge k−1|·|edge k|); −1 at a zero-length edge.
/// All four quotients are formed and then chosen, with no branch, so that
/// the compiler can pair them in vector registers (the values are those of
/// dividing only where the product is positive).
#[inline]
fn corner_sines_min(areas: &[f64; 4], edges: &[f64; 4]) -> f64 {
    let d = [
        edges[3] * edges[0],
        edges[0] * edges[1],
        edges[1] * edges[2],
        edges[2] * edges[3],
    ];
    let q = [
        areas[0] / d[0],
        areas[1] / d[1],
        areas[2] / d[2],
        areas[3] / d[3],
    ];
    let pick = |k: usize| if d[k] > 0.0 { q[k] } else { -1.0 };
    f64::INFINITY
        .min(pick(0))
        .min(pick(1))
        .min(pick(2))
        .min(pick(3))
}

/// Where the star's point may move towards `target` (the full step, else a
/// half, else a quarter) with the quads around it staying acceptable; None
/// if nowhere. The mesh is not touched, so points that share no quad can
/// be looked at the same time.
///
/// A step is taken when its worst quad is above 0 and at or above the
/// smaller of `accept` and the quality before the move. The quality before
/// is needed only once the full step ends below `accept` (most do not);
/// from then on the floor is known, and the half and quarter steps stop at
/// their first quad below it: the same decisions, fewer quads measured.
fn accepted_move(star: &Star, target: DVec2, accept: f64) -> Option<DVec2> {
    let old = star.at();
    // Through lerp like the shorter steps (its rounding is part of the result).
    let whole = old.lerp(target, 1.0);
    let full = star.quality_at_or_above(whole, accept);
    if full > 0.0 && full >= accept {
        return Some(whole);
    }
    // Past here the full step is below `accept`, so a quality before at or
    // above `accept` only needs to be known as such: it refuses the full
    // step and leaves `accept` as the floor, exactly as its value would.
    let before = star.quality_at_or_above(old, accept);
    if full > 0.0 && full >= before {
        return Some(whole);
    }
    let floor = accept.min(before);
    [0.5, 0.25]
        .into_iter()
        .map(|f| old.lerp(target, f))
        .find(|&at| star.all_quads_reach(at, floor))
}

/// Greedy colouring of `points` (ascending) so that no two points of one
/// class share a quad: a class can then move all at once, and the result
/// is that of moving its points one by one, in any order and on any number
/// of threads. Classes in colour order, points ascending within each.
pub(crate) fn independent_classes(
    mesh: &QuadMesh,
    around: &PointQuads,
    points: &[u32],
) -> Vec<Vec<u32>> {
    const NONE: u16 = u16::MAX;
    let mut colour = vec![NONE; mesh.points.len()];
    let mut classes: Vec<Vec<u32>> = Vec::new();
    let mut used: Vec<bool> = Vec::new();
    for &v in points {
        used.clear();
        used.resize(classes.len() + 1, false);
        for &q in around.of(v) {
            for &w in &mesh.quads[q as usize] {
                let c = colour[w as usize];
                if w != v && c != NONE {
                    used[c as usize] = true;
                }
            }
        }
        let c = used.iter().position(|u| !u).unwrap_or(classes.len());
        if c == classes.len() {
            classes.push(Vec::new());
        }
        colour[v as usize] = c as u16;
        classes[c].push(v);
    }
    classes
}

/// Moves v as [`accepted_move`] allows; false if it stays.
fn try_move(mesh: &mut QuadMesh, around: &PointQuads, v: u32, target: DVec2, accept: f64) -> bool {
    match accepted_move(&Star::gather(mesh, around, v), target, accept) {
        Some(at) => {
            mesh.points[v as usize] = at;
            true
        }
        None => false,
    }
}

/// Statistics of `relax`.
#[derive(Debug, Clone, Copy, Default)]
pub struct RelaxStats {
    pub sharp_corners: usize,
    pub moves_accepted: usize,
    pub moves_rejected: usize,
    /// Points looked at in the sweeps: each gathered, given its target and
    /// measured at one to four positions. Points passed over because
    /// nothing around them moved since their last look are not counted.
    /// The sweeps' cost is close to proportional to this count (the
    /// benchmark fits the wall stages' time to it).
    pub looks: usize,
    /// Quads still below `optimise_below` when the optimisation sweeps ran
    /// out (it stops early when none are left).
    pub poor_quads_left: usize,
}

/// Smoothing sweeps over the points near the walls (the uniform interior is
/// already made of squares). `frozen` points never move. With a field, wall
/// points are re-projected after each tangential move.
pub fn relax(
    mesh: &mut QuadMesh,
    topo: &Topology,
    field: Option<&Field>,
    frozen: &[bool],
    opts: &SmoothOptions,
) -> RelaxStats {
    relax_kept(mesh, topo, field, frozen, None, opts)
}

/// [`relax`] of a mesh most of whose points are `frozen`: the same moves,
/// to the bit, with the points that can move, their classes and the hill
/// climb's quads found from the free points' neighbourhood rather than by
/// passes over the whole mesh. The layers relax bands and spots of a mesh
/// of millions of quads, up to six times: the whole-mesh passes took 180
/// ms an insertion on an 8.2M-quad skyline however few points were free.
/// `poor_quads_left` counts only the poor quads with a free point, and
/// `sharp_corners` only the pinned points among the free active ones.
pub fn relax_free(
    mesh: &mut QuadMesh,
    topo: &Topology,
    frozen: &[bool],
    opts: &SmoothOptions,
) -> RelaxStats {
    let active = free_active_points(mesh, &topo.around, frozen);
    // Only the active points' pins are read (the moving points are among
    // them); a pass over every point cost 10 ms an insertion at 8.2M quads.
    let marks: Vec<bool> = active
        .par_iter()
        .map(|&v| is_pinned(mesh, &topo.ring, opts.feature_angle_deg, v))
        .collect();
    let mut pin = vec![false; mesh.points.len()];
    for (&v, mark) in active.iter().zip(marks) {
        pin[v as usize] = mark;
    }
    relax_among(mesh, topo, None, frozen, None, (active, pin), opts)
}

/// [`relax`], with the hill climb kept above `floor`'s heights.
fn relax_kept(
    mesh: &mut QuadMesh,
    topo: &Topology,
    field: Option<&Field>,
    frozen: &[bool],
    floor: Option<&HeightFloor>,
    opts: &SmoothOptions,
) -> RelaxStats {
    let active = active_points(mesh, &topo.around);
    let pin = pinned(mesh, &topo.ring, opts.feature_angle_deg);
    relax_among(mesh, topo, field, frozen, floor, (active, pin), opts)
}

/// [`relax_kept`] over the `active` points (ascending): those of
/// [`active_points`], or as many of them as can move; with `pin`, the
/// [`pinned`] marks of (at least) those points.
fn relax_among(
    mesh: &mut QuadMesh,
    topo: &Topology,
    field: Option<&Field>,
    frozen: &[bool],
    floor: Option<&HeightFloor>,
    (active, pin): (Vec<u32>, Vec<bool>),
    opts: &SmoothOptions,
) -> RelaxStats {
    let (ring, around) = (&topo.ring, &topo.around);
    let mut stats = RelaxStats {
        sharp_corners: pin.par_iter().filter(|p| **p).count(),
        ..Default::default()
    };
    // Every other quad is square and none of its points moves: the poor
    // quads are found among these.
    let near = quads_around(mesh, around, &active);
    let movable: Vec<u32> = active
        .into_par_iter()
        .filter(|&v| !frozen[v as usize] && !pin[v as usize])
        .collect();
    let classes = independent_classes(mesh, around, &movable);
    let mut memo = SweepMemo::new(mesh.points.len(), true);
    sweep(mesh, topo, field, &classes, opts, &mut memo, &mut stats);
    let fixed = Fixed {
        frozen,
        pin: &pin,
        floor,
    };
    stats.poor_quads_left = optimise_worst(mesh, around, ring, &near, fixed, opts.optimise_below);
    stats
}

/// `opts.iterations` Gauss–Seidel sweeps by independent classes: each class
/// moves at once (in parallel), then the next sees its moves.
fn sweep(
    mesh: &mut QuadMesh,
    topo: &Topology,
    field: Option<&Field>,
    classes: &[Vec<u32>],
    opts: &SmoothOptions,
    memo: &mut SweepMemo,
    stats: &mut RelaxStats,
) {
    let (ring, around) = (&topo.ring, &topo.around);
    // One buffer for every class's outcomes: a fresh one per class was a
    // megabyte-sized allocation, its pages faulted in again each time.
    let mut moves: Vec<Outcome> = Vec::new();
    let table = StarTable::new(mesh, around, classes);
    for _ in 0..opts.iterations {
        for (c, class) in classes.iter().enumerate() {
            let tick = memo.next_tick();
            let stars = table.class(c);
            class
                .par_iter()
                .enumerate()
                .map_init(Star::empty, |star, (i, &v)| {
                    let quads = stars.quads_of(i);
                    if memo.unchanged_since_last_look(quads, v) {
                        return Outcome::Same;
                    }
                    star.refill_from(&mesh.points, quads, v);
                    look(star, mesh, ring, field, v, opts)
                })
                .collect_into_vec(&mut moves);
            memo.record_class(class, &moves, tick, &mut mesh.points, stats);
        }
    }
}

/// One look at v, its star filled: where it moves, or why it stays.
#[inline]
fn look(
    star: &Star,
    mesh: &QuadMesh,
    ring: &BoundaryRing,
    field: Option<&Field>,
    v: u32,
    opts: &SmoothOptions,
) -> Outcome {
    let centroid = || star.area_weighted_centroid();
    let Some(target) = target_of(mesh, ring, field, v, centroid) else {
        return Outcome::Stays;
    };
    if has_converged(star, target, opts.converged_step, opts.optimise_below) {
        return Outcome::Stays;
    }
    match accepted_move(star, target, opts.accept_quality) {
        Some(p) => Outcome::Moves(p),
        None => Outcome::Refused,
    }
}

/// True when the step from the star's point to `target` is shorter than
/// 1e-9 (in the mesh's units: pixels in the core stages, metres behind the
/// layers), or shorter than `fraction` of the shortest edge around it while
/// its quads are all `good` or better (the hill climb's `optimise_below`):
/// the point has converged, and moving it would only make its neighbours
/// look again. A point beside a poor or folded quad keeps taking its small
/// steps (without that, the core behind a layer on an 8 m skyline kept a
/// folded cell). Squared lengths, so the step test costs no square root.
fn has_converged(star: &Star, target: DVec2, fraction: f64, good: f64) -> bool {
    let step = target.distance_squared(star.at());
    if step < 1e-18 {
        return true;
    }
    fraction > 0.0
        && step < fraction * fraction * star.nearest_squared()
        && star.quality_at_or_above(star.at(), good) >= good
}

/// What one look at a point in a sweep came to.
enum Outcome {
    /// Nothing around it moved since its last look: that look stands.
    Same,
    /// No target, the target is where it stands, or the point has
    /// converged (`has_converged`).
    Stays,
    /// The move towards the target was refused at every step length.
    Refused,
    Moves(DVec2),
}

/// When each point was last looked at and last moved, in ticks (one tick
/// per class of a sweep), so that a point whose quads saw no move since its
/// last look is not looked at again: the look would come to the same, so
/// skipping it changes no byte. In the core's own smoothing nearly every
/// point's neighbours keep moving, so little is skipped; behind the layers,
/// where converged points stay put, whole regions fall quiet.
struct SweepMemo {
    /// False: every point is looked at in every sweep (the tests' reference).
    remembers: bool,
    tick: u32,
    /// Tick of the last look; 0 before the first.
    looked: Vec<u32>,
    /// Tick of the last move; 0 if never moved.
    moved: Vec<u32>,
    /// Whether the last look was a refused move (counted again when the
    /// look is skipped, so the statistics stay those of a full sweep).
    refused: Vec<bool>,
}

impl SweepMemo {
    fn new(points: usize, remembers: bool) -> Self {
        SweepMemo {
            remembers,
            tick: 0,
            looked: vec![0; points],
            moved: vec![0; points],
            refused: vec![false; points],
        }
    }

    fn next_tick(&mut self) -> u32 {
        self.tick += 1;
        self.tick
    }

    /// True when v was looked at before and neither v nor any point of its
    /// quads moved since, i.e. every such point last moved before v's last
    /// look. A point of v's own class cannot have moved in v's tick
    /// (classes share no quad), and v itself moving at its look makes
    /// `moved == looked`, which is not before it: v is looked at again.
    /// `quads`: the corner ids of v's quads.
    fn unchanged_since_last_look(&self, quads: &[[u32; 4]], v: u32) -> bool {
        let last = self.looked[v as usize];
        self.remembers
            && last != 0
            && quads
                .iter()
                .all(|ids| ids.iter().all(|&w| self.moved[w as usize] < last))
    }

    /// Writes back one class's outcomes (`moves[i]` is `class[i]`'s), in
    /// parallel over ranges of point ids: a class's points are distinct and
    /// ascending, so each range holds a run of them and the ranges touch
    /// disjoint slices. Written one by one, this was 8 % of a sweep's time
    /// at 2 threads and did not shrink with them. The counts are integer
    /// sums, and each point's entries are written once, so neither depends
    /// on how the ranges fall.
    fn record_class(
        &mut self,
        class: &[u32],
        moves: &[Outcome],
        tick: u32,
        points: &mut [DVec2],
        stats: &mut RelaxStats,
    ) {
        debug_assert!(class.windows(2).all(|w| w[0] < w[1]), "a class ascends");
        let range = record_range(points.len(), class.len());
        let tally = points
            .par_chunks_mut(range)
            .zip(self.looked.par_chunks_mut(range))
            .zip(self.moved.par_chunks_mut(range))
            .zip(self.refused.par_chunks_mut(range))
            .enumerate()
            .map(|(r, (((points, looked), moved), refused))| {
                let start = r * range;
                let first = class.partition_point(|&v| (v as usize) < start);
                let end = class.partition_point(|&v| (v as usize) < start + range);
                let mut range = MemoRange {
                    start,
                    points,
                    looked,
                    moved,
                    refused,
                };
                let mut tally = Tally::default();
                for (&v, outcome) in class[first..end].iter().zip(&moves[first..end]) {
                    range.record(v as usize, tick, outcome, &mut tally);
                }
                tally
            })
            .reduce(Tally::default, Tally::plus);
        stats.moves_accepted += tally.accepted;
        stats.moves_rejected += tally.rejected;
        stats.looks += tally.looks;
    }
}

/// Point ids per piece of [`SweepMemo::record_class`]'s write-back: at
/// least `RECORD_RANGE_MIN`, and at most `RECORD_PIECES` pieces over the
/// mesh, since every piece costs a task and two binary searches even where
/// the class has no point (a 4.6M-point mesh would have about 280 pieces of
/// 16,384 ids for every class). A class of fewer than `RECORD_SERIAL_BELOW`
/// points is one piece, written on the calling thread.
fn record_range(points: usize, class: usize) -> usize {
    if class < RECORD_SERIAL_BELOW {
        points.max(1)
    } else {
        points.div_ceil(RECORD_PIECES).max(RECORD_RANGE_MIN)
    }
}

const RECORD_RANGE_MIN: usize = 1 << 14;
const RECORD_PIECES: usize = 32;
const RECORD_SERIAL_BELOW: usize = 4096;

/// The counts one piece of the write-back adds to [`RelaxStats`].
#[derive(Default, Clone, Copy)]
struct Tally {
    accepted: usize,
    rejected: usize,
    looks: usize,
}

impl Tally {
    fn plus(self, o: Tally) -> Tally {
        Tally {
            accepted: self.accepted + o.accepted,
            rejected: self.rejected + o.rejected,
            looks: self.looks + o.looks,
        }
    }
}

/// The points and memo entries of ids `start..start + len`.
struct MemoRange<'a> {
    start: usize,
    points: &'a mut [DVec2],
    looked: &'a mut [u32],
    moved: &'a mut [u32],
    refused: &'a mut [bool],
}

impl MemoRange<'_> {
    fn record(&mut self, v: usize, tick: u32, outcome: &Outcome, tally: &mut Tally) {
        let i = v - self.start;
        match outcome {
            Outcome::Same => {
                // Counted as the skipped look came out last time, so the
                // statistics stay those of a full sweep.
                tally.rejected += self.refused[i] as usize;
                return;
            }
            Outcome::Stays => self.refused[i] = false,
            Outcome::Refused => {
                self.refused[i] = true;
                tally.rejected += 1;
            }
            Outcome::Moves(p) => {
                self.points[i] = *p;
                self.moved[i] = tick;
                self.refused[i] = false;
                tally.accepted += 1;
            }
        }
        tally.looks += 1;
        self.looked[i] = tick;
    }
}

/// Hill-climbing on the worst of the `candidates` (the only quads that can
/// be poor): each free interior point of a quad
/// whose scaled Jacobian is below `threshold` tries eight directions at a
/// shrinking step and keeps the position that raises the worst scaled
/// Jacobian around it the most. Laplacian-type smoothing cannot undo the
/// kinks that templates leave next to sharp corners; this can.
fn optimise_worst(
    mesh: &mut QuadMesh,
    around: &PointQuads,
    ring: &BoundaryRing,
    candidates: &[u32],
    fixed: Fixed,
    threshold: f64,
) -> usize {
    let floor = fixed.floor;
    let poor = |mesh: &QuadMesh, quads: &[u32]| -> Vec<u32> {
        quads
            .par_iter()
            .copied()
            .filter(|&q| move_quality(mesh.corners(q as usize)) < threshold)
            .collect()
    };
    let mut worst = poor(mesh, candidates);
    for _sweep in 0..OPTIMISE_SWEEPS {
        let mut bad: Vec<u32> = worst
            .iter()
            .flat_map(|&q| mesh.quads[q as usize])
            .filter(|&v| {
                !fixed.frozen[v as usize] && !fixed.pin[v as usize] && !ring.is_boundary(v)
            })
            .collect();
        bad.sort_unstable();
        bad.dedup();
        if bad.is_empty() {
            break;
        }
        for class in independent_classes(mesh, around, &bad) {
            let moved: Vec<DVec2> = class
                .par_iter()
                .map(|&v| match floor.and_then(|f| f.of(mesh, v)) {
                    Some(keep) => hill_climb_kept(mesh, around, v, keep),
                    None => hill_climb(mesh, around, v),
                })
                .collect();
            for (&v, p) in class.iter().zip(moved) {
                mesh.points[v as usize] = p;
            }
        }
        worst = poor(mesh, &touched_since(&worst, &bad, around, candidates));
    }
    worst.len()
}

/// The candidates whose quality can have changed since `worst` was found,
/// with `worst` itself: the quads around the climbed points (no other
/// point moved) and the poor quads (those whose points are all fixed stay
/// poor). Every other candidate was not poor and is as it was, so
/// measuring these alone finds the same poor quads, ascending, as
/// measuring all candidates again (which was 3 % of a skyline run).
fn touched_since(
    worst: &[u32],
    climbed: &[u32],
    around: &PointQuads,
    candidates: &[u32],
) -> Vec<u32> {
    let mut quads: Vec<u32> = climbed
        .iter()
        .flat_map(|&v| around.of(v).iter().copied())
        .filter(|q| candidates.binary_search(q).is_ok())
        .chain(worst.iter().copied())
        .collect();
    quads.sort_unstable();
    quads.dedup();
    quads
}

/// The points the hill climb must leave: frozen by the caller, or pinned
/// sharp corners; and the clean-up layer's height floors, if any.
#[derive(Clone, Copy)]
struct Fixed<'a> {
    frozen: &'a [bool],
    pin: &'a [bool],
    floor: Option<&'a HeightFloor>,
}

/// Hill-climbing sweeps over the worst quads.
const OPTIMISE_SWEEPS: usize = 4;

/// The eight unit directions of the hill climb, k·45°, computed once.
fn climb_directions() -> &'static [DVec2; 8] {
    static DIRS: std::sync::OnceLock<[DVec2; 8]> = std::sync::OnceLock::new();
    DIRS.get_or_init(|| {
        std::array::from_fn(|k| {
            let a = k as f64 * std::f64::consts::FRAC_PI_4;
            DVec2::new(a.cos(), a.sin())
        })
    })
}

/// The position the hill climb takes v to (the mesh is not touched).
fn hill_climb(mesh: &QuadMesh, around: &PointQuads, v: u32) -> DVec2 {
    hill_climb_kept(mesh, around, v, |_| true)
}

/// [`hill_climb`] through the positions `allowed` admits only.
fn hill_climb_kept(
    mesh: &QuadMesh,
    around: &PointQuads,
    v: u32,
    allowed: impl Fn(DVec2) -> bool,
) -> DVec2 {
    let star = Star::gather(mesh, around, v);
    // A trial is taken only above the best so far by 1e-9. Once that is at
    // or above what the corners opposite v allow, no trial can be (a
    // quarter of the climbs start there, next to a poor corner v cannot
    // reach), so the climb stops where all 192 trials would leave it. (A
    // narrower choice of positions only lowers what can be reached.)
    let ceiling = star.opposite_corners_floor();
    climb(star, ceiling, allowed)
}

/// Eight directions at a shrinking step, 24 rounds, keeping each trial that
/// `allowed` admits and that raises the star's worst quality by more than
/// 1e-9; stops early once `ceiling` (a bound on that quality) leaves no
/// room for such a trial.
fn climb(mut star: Star, ceiling: f64, allowed: impl Fn(DVec2) -> bool) -> DVec2 {
    // Start from a quarter of the mean edge length around v: slivers have a
    // tiny shortest edge, and a step scaled by it could not travel far
    // enough to open them.
    let mut step = 0.25 * star.mean_edge_length();
    let mut best = star.quality();
    let mut at = star.at();
    let dirs = climb_directions();
    for _ in 0..24 {
        if ceiling <= best + 1e-9 {
            break;
        }
        let mut improved = false;
        for dir in dirs {
            let cand = at + *dir * step;
            if !allowed(cand) {
                continue;
            }
            if let Some(q) = star.quality_above(cand, best + 1e-9) {
                best = q;
                at = cand;
                improved = true;
            }
        }
        if !improved {
            step *= 0.5;
        }
    }
    at
}

/// The quads around `points`, ascending, each once (marked, then read off
/// in order: sorting the list of every point's quads took 3 % of a run).
/// The marks are set in parallel: every store writes `true`, so the marks
/// are the same whichever thread sets one first.
fn quads_around(mesh: &QuadMesh, around: &PointQuads, points: &[u32]) -> Vec<u32> {
    use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
    let marked: Vec<AtomicBool> = (0..mesh.quads.len())
        .into_par_iter()
        .map(|_| AtomicBool::new(false))
        .collect();
    points.par_iter().for_each(|&v| {
        for &q in around.of(v) {
            marked[q as usize].store(true, Relaxed);
        }
    });
    (0..mesh.quads.len() as u32)
        .into_par_iter()
        .filter(|&q| marked[q as usize].load(Relaxed))
        .collect()
}

/// Points of non-square quads and two rings around them, ascending.
fn active_points(mesh: &QuadMesh, around: &PointQuads) -> Vec<u32> {
    let distorted: Vec<usize> = (0..mesh.quads.len())
        .into_par_iter()
        .filter(|&q| is_distorted(mesh, q))
        .collect();
    let on = within_two_rings_of(mesh, around, &distorted);
    (0..on.len() as u32)
        .into_par_iter()
        .filter(|&v| on[v as usize])
        .collect()
}

/// The points of [`active_points`] that are not `frozen`, ascending, found
/// without measuring every quad: a point is active when a distorted quad
/// has a corner within two rings of it, and such a quad lies around the
/// free points' two-ring neighbourhood, so only those quads are measured.
fn free_active_points(mesh: &QuadMesh, around: &PointQuads, frozen: &[bool]) -> Vec<u32> {
    let free: Vec<u32> = (0..mesh.points.len() as u32)
        .into_par_iter()
        .filter(|&v| !frozen[v as usize])
        .collect();
    let (_, reach) = crate::topology::points_within_rings_listed(mesh, around, &free, 2);
    let distorted: Vec<usize> = quads_around(mesh, around, &reach)
        .into_par_iter()
        .map(|q| q as usize)
        .filter(|&q| is_distorted(mesh, q))
        .collect();
    let on = within_two_rings_of(mesh, around, &distorted);
    free.into_par_iter().filter(|&v| on[v as usize]).collect()
}

/// A quad that is not a square (to the smoother's tolerance).
fn is_distorted(mesh: &QuadMesh, q: usize) -> bool {
    min_corner_sine(mesh.corners(q)) < 0.99 || aspect(mesh.corners(q)) > 1.05
}

/// Marks the points within two rings of the corners of the `distorted` quads.
fn within_two_rings_of(mesh: &QuadMesh, around: &PointQuads, distorted: &[usize]) -> Vec<bool> {
    // Collected as whole quads, then flattened: an indexed collect writes
    // in place, where a flat map's is a chain of pieces appended.
    let seeds: Vec<[u32; 4]> = distorted.par_iter().map(|&q| mesh.quads[q]).collect();
    let seeds = seeds.into_flattened();
    crate::topology::points_within_rings(mesh, around, &seeds, 2)
}

fn aspect(p: [DVec2; 4]) -> f64 {
    let x1 = (p[1] + p[2] - p[0] - p[3]).length();
    let x2 = (p[2] + p[3] - p[0] - p[1]).length();
    x1.max(x2) / x1.min(x2).max(1e-300)
}

/// Where smoothing would take v: the area-weighted centroid of its quads
/// inside, a slide along the wall (re-projected onto the contour with a
/// field) or along the frame on the boundary; None where v must stay.
pub(crate) fn smoothing_target(
    mesh: &QuadMesh,
    ring: &BoundaryRing,
    around: &PointQuads,
    field: Option<&Field>,
    v: u32,
) -> Option<DVec2> {
    target_of(mesh, ring, field, v, || {
        Star::gather(mesh, around, v).area_weighted_centroid()
    })
}

/// [`smoothing_target`] with the interior target from `centroid`, called
/// for interior points only (boundary targets need no quads around v).
fn target_of(
    mesh: &QuadMesh,
    ring: &BoundaryRing,
    field: Option<&Field>,
    v: u32,
    centroid: impl FnOnce() -> DVec2,
) -> Option<DVec2> {
    if ring.is_boundary(v) {
        boundary_target(mesh, ring, field, v)
    } else {
        Some(centroid())
    }
}

fn boundary_target(
    mesh: &QuadMesh,
    ring: &BoundaryRing,
    field: Option<&Field>,
    v: u32,
) -> Option<DVec2> {
    let tag = mesh.tags[v as usize];
    let pos = |i: u32| mesh.points[i as usize];
    let (p, w) = (ring.prev[v as usize], ring.next[v as usize]);
    let mid = 0.5 * (pos(p) + pos(w));
    if tag.frame != 0 {
        // Slide along the frame line only when both neighbours are on it.
        let shared = tag.frame & mesh.tags[p as usize].frame & mesh.tags[w as usize].frame;
        let q = pos(v);
        return match shared {
            1 | 2 => Some(DVec2::new(q.x, mid.y)),
            4 | 8 => Some(DVec2::new(mid.x, q.y)),
            _ => None,
        };
    }
    let t = (pos(w) - pos(p)).normalize_or_zero();
    let q = pos(v);
    let slid = q + t * (mid - q).dot(t);
    let Some(field) = field else {
        return Some(slid);
    };
    let n = t.perp();
    let reach = 0.5 * pos(p).distance(pos(w));
    Some(contour_along(field, slid, n, reach).unwrap_or(slid))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::PointTag;

    /// An n×n grid of unit squares whose interior points are shifted by a
    /// fixed pseudo-random pattern (up to a third of a cell), so that the
    /// smoother has work everywhere.
    fn shaken_grid(n: usize) -> QuadMesh {
        let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
        let mut m = QuadMesh::default();
        for j in 0..=n {
            for i in 0..=n {
                let frame = i == 0 || j == 0 || i == n || j == n;
                let k = (i * 7919 + j * 104_729) % 1000;
                let shift = if frame {
                    DVec2::ZERO
                } else {
                    DVec2::new(
                        k as f64 / 1500.0 - 0.33,
                        (k * 37 % 1000) as f64 / 1500.0 - 0.33,
                    )
                };
                m.points.push(DVec2::new(i as f64, j as f64) + shift);
                m.tags.push(PointTag {
                    frame: if frame { 1 } else { 0 },
                    wall: false,
                });
            }
        }
        for j in 0..n {
            for i in 0..n {
                m.quads
                    .push([id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        m
    }

    /// The shaken 12×12 grid after `opts.iterations` sweeps over its interior
    /// points whose index `moves` admits.
    fn swept(
        opts: &SmoothOptions,
        remembers: bool,
        moves: impl Fn(u32) -> bool,
    ) -> (QuadMesh, RelaxStats, usize) {
        let mut mesh = shaken_grid(12);
        let topo = Topology::new(&mesh);
        let interior: Vec<u32> = (0..mesh.points.len() as u32)
            .filter(|&v| !topo.ring.is_boundary(v) && moves(v))
            .collect();
        let classes = independent_classes(&mesh, &topo.around, &interior);
        let mut memo = SweepMemo::new(mesh.points.len(), remembers);
        let mut stats = RelaxStats::default();
        sweep(
            &mut mesh, &topo, None, &classes, opts, &mut memo, &mut stats,
        );
        (mesh, stats, interior.len())
    }

    /// The climb of every interior point of a grid shaken by `jitter` (up
    /// to almost half a cell, so that some quads are poor or folded), with
    /// the opposite corners' ceiling and without: (with, without, climbs
    /// that stopped early).
    fn climbs_both_ways(jitter: &[(f64, f64)]) -> (Vec<DVec2>, Vec<DVec2>, usize) {
        let mut mesh = shaken_grid(4);
        for (v, d) in (0..mesh.points.len())
            .filter(|&v| mesh.tags[v].frame == 0)
            .zip(jitter)
        {
            mesh.points[v] += DVec2::new(d.0, d.1);
        }
        let topo = Topology::new(&mesh);
        let interior = (0..mesh.points.len() as u32).filter(|&v| !topo.ring.is_boundary(v));
        let (mut with, mut without, mut early) = (Vec::new(), Vec::new(), 0);
        for v in interior {
            let star = Star::gather(&mesh, &topo.around, v);
            early += (star.opposite_corners_floor() <= star.quality() + 1e-9) as usize;
            with.push(hill_climb(&mesh, &topo.around, v));
            without.push(climb(
                Star::gather(&mesh, &topo.around, v),
                f64::INFINITY,
                |_| true,
            ));
        }
        (with, without, early)
    }

    /// A quad near the unit square, its corners shifted by `jitter` (some
    /// are poor, some folded), scaled by `scale`.
    fn jittered_quad(jitter: &[(f64, f64)], scale: f64) -> [DVec2; 4] {
        let unit = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)];
        std::array::from_fn(|k| {
            DVec2::new(unit[k].0 + jitter[k].0, unit[k].1 + jitter[k].1) * scale
        })
    }

    proptest::proptest! {
        /// Where the sure bound says a quad reaches the floor, its move
        /// quality does: at scales from 1e-6 to 1e6, at the edges of the
        /// bound's range (1e-140, 1e74), with floors a hair from the
        /// quality and floors down to 1e-200.
        #[test]
        fn a_sure_answer_is_the_move_qualitys(
            jitter in proptest::collection::vec((-0.6f64..0.6, -0.6f64..0.6), 4),
            scale_exp in -6.0f64..6.0,
            floor in 0.01f64..1.2,
            hair in -1e-11f64..1e-11,
        ) {
            for scale in [10f64.powf(scale_exp), 1e-140, 1e74] {
                let p = jittered_quad(&jitter, scale);
                let q = move_quality(p);
                for f in [floor, q * (1.0 + hair), q, floor * 1e-100, floor * 1e-200] {
                    if surely_reaches(&p, f) {
                        proptest::prop_assert!(q >= f, "quality {q} below floor {f} at scale {scale}");
                    }
                    if surely_below(&p, f) {
                        proptest::prop_assert!(q < f, "quality {q} not below floor {f} at scale {scale}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_sure_refusal_refuses_poor_quads_and_no_sound_ones() {
        let square = jittered_quad(&[(0.0, 0.0); 4], 0.25);
        assert!(!surely_below(&square, 0.999_999) && !surely_below(&square, 1.0));
        assert!(surely_below(&square, 1.001), "the common case is answered");
        let sheared =
            [(0.0, 0.0), (1.0, 0.0), (1.75, 1.0), (0.75, 1.0)].map(|(x, y)| DVec2::new(x, y));
        assert!(surely_below(&sheared, 0.81) && !surely_below(&sheared, 0.79));
        assert!(!surely_below(&sheared, 0.8), "within the margin: unsure");
        // Folded: a corner of negative area refuses any floor it may judge.
        let folded =
            [(0.0, 0.0), (1.0, 0.0), (0.2, 0.2), (0.0, 1.0)].map(|(x, y)| DVec2::new(x, y));
        assert!(move_quality(folded) < 0.0 && surely_below(&folded, 0.01));
        // Never sure of what a NaN or an infinity measures, of a collapsed
        // edge, or below the range's floor.
        for bad in [DVec2::NAN, DVec2::INFINITY] {
            for k in 0..4 {
                let mut p = square;
                p[k] = bad;
                assert!(!surely_below(&p, 0.9), "{p:?}");
            }
        }
        let collapsed = [DVec2::ZERO, DVec2::X, DVec2::X, DVec2::Y];
        assert!(!surely_below(&collapsed, 0.9));
        assert!(!surely_below(&folded, 1e-4));
    }

    #[test]
    fn the_sure_bound_clears_sound_quads_and_no_bad_ones() {
        // The bound is only worth having if it answers for the common case.
        let square = jittered_quad(&[(0.0, 0.0); 4], 0.25);
        assert!(surely_reaches(&square, 0.7));
        assert!(surely_reaches(&square, 0.999_999));
        assert!(!surely_reaches(&square, 1.0), "within the margin: unsure");
        // A sheared quad (corner sine 0.8) clears 0.79, not 0.81.
        let sheared =
            [(0.0, 0.0), (1.0, 0.0), (1.75, 1.0), (0.75, 1.0)].map(|(x, y)| DVec2::new(x, y));
        assert!((move_quality(sheared) - 0.8).abs() < 1e-12);
        assert!(surely_reaches(&sheared, 0.79));
        assert!(!surely_reaches(&sheared, 0.81));
        // Thin but square (edge ratio 1/200): the cap, 0.5, decides.
        let thin =
            [(0.0, 0.0), (200.0, 0.0), (200.0, 1.0), (0.0, 1.0)].map(|(x, y)| DVec2::new(x, y));
        assert!(surely_reaches(&thin, 0.49));
        assert!(!surely_reaches(&thin, 0.51));
        // Folded, collapsed, NaN: never sure, whatever the floor.
        let folded =
            [(0.0, 0.0), (1.0, 0.0), (0.2, 0.2), (0.0, 1.0)].map(|(x, y)| DVec2::new(x, y));
        let collapsed = [DVec2::ZERO, DVec2::X, DVec2::X, DVec2::Y];
        let mut broken = vec![folded, collapsed];
        // A NaN or an infinity at each corner in turn (the longest and
        // shortest edges are picked by plain comparisons, which a NaN
        // square would fool: the corners' tests must refuse it first).
        for bad in [
            DVec2::NAN,
            DVec2::INFINITY,
            DVec2::new(1.0, f64::NEG_INFINITY),
        ] {
            for k in 0..4 {
                let mut p = square;
                p[k] = bad;
                broken.push(p);
            }
        }
        for p in broken {
            assert!(!surely_reaches(&p, 1e-6), "{p:?}");
        }
        assert!(!surely_reaches(&square, 0.0) && !surely_reaches(&square, -1.0));
        // Outside the range where squares stay normal numbers: a floor
        // whose square underflows against a flat quad's products, and a
        // quad so large that its squared edges overflow. Both would pass
        // without the range checks, yet neither reaches its floor.
        let flat =
            [(0.0, 0.0), (1.0, 0.0), (2.0, 1e-300), (1.0, 1e-300)].map(|(x, y)| DVec2::new(x, y));
        assert!(move_quality(flat) < 5e-300);
        assert!(!surely_reaches(&flat, 5e-300));
        let huge = [
            (0.0, 0.0),
            (1.0, 0.0),
            (1.0 + 0.99995, 0.01),
            (0.99995, 0.01),
        ]
        .map(|(x, y)| DVec2::new(x, y) * 1e155);
        assert!(move_quality(huge) < 0.7);
        assert!(!surely_reaches(&huge, 0.7));
    }

    /// The hill-climbing sweeps as they were before `touched_since`: every
    /// candidate measured again at each sweep (the reference).
    fn optimise_worst_recounting(
        mesh: &mut QuadMesh,
        topo: &Topology,
        candidates: &[u32],
        fixed: Fixed,
        threshold: f64,
    ) -> usize {
        let poor = |mesh: &QuadMesh| -> Vec<u32> {
            candidates
                .iter()
                .copied()
                .filter(|&q| move_quality(mesh.corners(q as usize)) < threshold)
                .collect()
        };
        for _sweep in 0..OPTIMISE_SWEEPS {
            let mut bad: Vec<u32> = poor(mesh)
                .into_iter()
                .flat_map(|q| mesh.quads[q as usize])
                .filter(|&v| {
                    !fixed.frozen[v as usize] && !fixed.pin[v as usize] && !topo.ring.is_boundary(v)
                })
                .collect();
            bad.sort_unstable();
            bad.dedup();
            if bad.is_empty() {
                break;
            }
            for class in independent_classes(mesh, &topo.around, &bad) {
                let moved: Vec<DVec2> = class
                    .iter()
                    .map(|&v| hill_climb(mesh, &topo.around, v))
                    .collect();
                for (&v, p) in class.iter().zip(moved) {
                    mesh.points[v as usize] = p;
                }
            }
        }
        poor(mesh).len()
    }

    proptest::proptest! {
        /// Measuring only the quads around the climbed points (and the
        /// poor ones) leaves every point where measuring every candidate
        /// at each sweep leaves it, and counts the same poor quads; with
        /// frozen points and a high threshold, some stay poor.
        #[test]
        fn the_climbs_remeasure_only_what_they_touched(
            jitter in proptest::collection::vec((-0.45f64..0.45, -0.45f64..0.45), 25),
            frozen_mask in proptest::collection::vec(proptest::bool::weighted(0.2), 49),
            kept in proptest::collection::vec(proptest::bool::weighted(0.8), 36),
            threshold in 0.5f64..0.95,
        ) {
            let mut mesh = shaken_grid(6);
            for (v, d) in (0..mesh.points.len())
                .filter(|&v| mesh.tags[v].frame == 0)
                .zip(&jitter)
            {
                mesh.points[v] += DVec2::new(d.0, d.1);
            }
            let topo = Topology::new(&mesh);
            let candidates: Vec<u32> = (0..mesh.quads.len() as u32).filter(|&q| kept[q as usize]).collect();
            let frozen = &frozen_mask[..mesh.points.len()];
            let pin = vec![false; mesh.points.len()];
            let fixed = Fixed {
                frozen,
                pin: &pin,
                floor: None,
            };
            let mut reference = mesh.clone();
            let want = optimise_worst_recounting(&mut reference, &topo, &candidates, fixed, threshold);
            let got = optimise_worst(&mut mesh, &topo.around, &topo.ring, &candidates, fixed, threshold);
            proptest::prop_assert_eq!(got, want);
            proptest::prop_assert_eq!(mesh.points, reference.points);
        }

        /// Stopping at the opposite corners' ceiling leaves every climb
        /// where the full 24 rounds leave it, to the bit.
        #[test]
        fn the_climbs_ceiling_changes_no_bit(
            jitter in proptest::collection::vec((-0.45f64..0.45, -0.45f64..0.45), 9),
        ) {
            let (with, without, _) = climbs_both_ways(&jitter);
            proptest::prop_assert_eq!(with, without);
        }
    }

    #[test]
    fn a_poor_corner_opposite_the_point_ends_the_climb_at_once() {
        // The first interior point pushed 0.4 cells along the diagonal
        // leaves the quad between it and the grid's centre a nearly flat
        // corner there, which the point across that quad cannot change.
        let mut jitter = vec![(0.0, 0.0); 9];
        jitter[0] = (0.4, 0.4);
        let (with, without, early) = climbs_both_ways(&jitter);
        assert!(early > 0, "some climb must start at its ceiling");
        assert_eq!(with, without);
    }

    /// Writes `class` back through `record_class` and checks every point
    /// and count against the outcomes, one by one.
    fn check_write_back(n: usize, class: &[u32]) {
        let outcome = |i: usize| match i % 4 {
            0 => Outcome::Same,
            1 => Outcome::Stays,
            2 => Outcome::Refused,
            _ => Outcome::Moves(DVec2::new(i as f64, -(i as f64))),
        };
        let moves: Vec<Outcome> = (0..class.len()).map(outcome).collect();
        let mut memo = SweepMemo::new(n, true);
        // Half the points were refused at their last look, so the skipped
        // looks count one way or the other.
        for v in (0..n).step_by(2) {
            memo.refused[v] = true;
        }
        let mut points = vec![DVec2::ZERO; n];
        let mut stats = RelaxStats::default();
        let tick = 7;
        memo.record_class(class, &moves, tick, &mut points, &mut stats);
        let (mut accepted, mut rejected, mut looks) = (0, 0, 0);
        for (i, &v) in class.iter().enumerate() {
            let v = v as usize;
            let was_refused = v % 2 == 0;
            match i % 4 {
                0 => {
                    rejected += was_refused as usize;
                    assert_eq!(memo.looked[v], 0, "a skipped look keeps its tick");
                    assert_eq!(memo.refused[v], was_refused);
                    continue;
                }
                1 => assert!(!memo.refused[v]),
                2 => {
                    assert!(memo.refused[v]);
                    rejected += 1;
                }
                _ => {
                    assert_eq!(points[v], DVec2::new(i as f64, -(i as f64)));
                    assert_eq!(memo.moved[v], tick);
                    assert!(!memo.refused[v]);
                    accepted += 1;
                }
            }
            looks += 1;
            assert_eq!(memo.looked[v], tick, "point {v}");
        }
        assert_eq!(
            (stats.moves_accepted, stats.moves_rejected, stats.looks),
            (accepted, rejected, looks)
        );
        // Points outside the class are untouched.
        let moved_outside = (0..n as u32)
            .filter(|v| class.binary_search(v).is_err())
            .any(|v| points[v as usize] != DVec2::ZERO || memo.looked[v as usize] != 0);
        assert!(!moved_outside);
    }

    #[test]
    fn the_write_back_over_ranges_is_the_one_by_one_write() {
        // Points over four pieces of ids, with points on both sides of each
        // piece boundary, and every kind of outcome: a small class (one
        // piece, written serially) and a large one (in parallel).
        let n = 3 * RECORD_RANGE_MIN + 5;
        let range = RECORD_RANGE_MIN as u32;
        let sparse: Vec<u32> = (0..n as u32)
            .filter(|v| v % 997 == 3 || v % range < 2 || v % 1024 == 1023)
            .collect();
        let dense: Vec<u32> = (0..n as u32)
            .filter(|v| v % 7 == 2 || v % range < 2 || v % range == range - 1)
            .collect();
        assert!(sparse.len() < RECORD_SERIAL_BELOW && dense.len() >= RECORD_SERIAL_BELOW);
        assert_eq!(record_range(n, sparse.len()), n);
        assert_eq!(record_range(n, dense.len()), RECORD_RANGE_MIN);
        for class in [sparse, dense] {
            assert!(class.iter().any(|&v| v as usize > 3 * RECORD_RANGE_MIN));
            check_write_back(n, &class);
        }
        // Large meshes get larger pieces, never more than RECORD_PIECES.
        let big: usize = 10_000_000;
        assert!(big.div_ceil(record_range(big, big)) <= RECORD_PIECES);
    }

    #[test]
    fn skipping_unchanged_points_gives_the_same_bits_and_counts() {
        let opts = SmoothOptions {
            iterations: 40,
            ..Default::default()
        };
        // All interior points; then every third point of every third row,
        // whose neighbours stay put, so that a point is looked at again
        // only because it moved itself (its area-weighted target follows).
        let every_third = |v: u32| v % 3 == 0 && (v / 13) % 3 == 0;
        // In the first set, some point keeps moving in every sweep; in the
        // second, the points settle and their looks are skipped.
        let sets = [
            (&(|_| true) as &dyn Fn(u32) -> bool, false),
            (&every_third, true),
        ];
        for (moves, settles) in sets {
            let (reference, full, movable) = swept(&opts, false, moves);
            let (remembered, skipping, _) = swept(&opts, true, moves);
            assert!(full.moves_accepted > 0, "the shaken grid must move");
            assert_eq!(reference.points, remembered.points);
            assert_eq!(full.moves_accepted, skipping.moves_accepted);
            assert_eq!(full.moves_rejected, skipping.moves_rejected);
            // Without the memo every movable point is looked at in every
            // sweep; with it, the skipped looks are not counted.
            assert_eq!(full.looks, movable * opts.iterations as usize);
            assert!(skipping.looks <= full.looks);
            assert_eq!(
                skipping.looks < full.looks,
                settles,
                "{} looks against {}",
                skipping.looks,
                full.looks
            );
        }
    }

    #[test]
    fn a_converged_step_tolerance_stops_small_moves_only() {
        let exact = SmoothOptions {
            iterations: 40,
            ..Default::default()
        };
        let tolerant = SmoothOptions {
            converged_step: 0.03,
            ..exact.clone()
        };
        let (_, all, _) = swept(&exact, true, |_| true);
        let (mesh, fewer, _) = swept(&tolerant, true, |_| true);
        assert!(fewer.moves_accepted > 0);
        assert!(
            fewer.moves_accepted < all.moves_accepted / 2,
            "{} of {} moves",
            fewer.moves_accepted,
            all.moves_accepted
        );
        // What it leaves is still smoothed: every quad well shaped.
        let worst = (0..mesh.quads.len())
            .map(|q| min_corner_sine(mesh.corners(q)))
            .fold(f64::INFINITY, f64::min);
        assert!(worst > 0.9, "worst corner sine {worst}");
    }

    /// One dual quad [a, b, c, d] whose first three points lie on a wall
    /// below it, with b at `b`; d is in the fluid above.
    fn quad_on_wall(b: DVec2) -> (QuadMesh, Topology) {
        let wall = PointTag {
            frame: 0,
            wall: true,
        };
        let mesh = QuadMesh {
            points: vec![
                DVec2::new(0.0, 0.0),
                b,
                DVec2::new(2.0, 0.0),
                DVec2::new(1.0, 1.0),
            ],
            tags: vec![wall, wall, wall, PointTag::INTERIOR],
            quads: vec![[0, 1, 2, 3]],
        };
        let topo = Topology::new(&mesh);
        (mesh, topo)
    }

    #[test]
    fn reflex_at_smooth_wall_sees_a_bulging_wall_only() {
        let reflex = |b: DVec2| {
            let (mesh, topo) = quad_on_wall(b);
            let areas = corner_areas(mesh.corners(0));
            reflex_at_smooth_wall(&mesh, &topo.ring, 0, &areas, 30.0)
        };
        // A wall bulging 0.1 into the fluid turns by 11.4° at b: reflex there.
        assert!(reflex(DVec2::new(1.0, 0.1)));
        // Bulging 0.8, it turns by 77°: a sharp corner, not a smooth wall.
        assert!(!reflex(DVec2::new(1.0, 0.8)));
        // Sagging away from the fluid, the corner at b is convex.
        assert!(!reflex(DVec2::new(1.0, -0.1)));
    }

    /// A quad [0, 1, 2, 3] with corner 1 at `angle_deg` (the edges to
    /// corners 0 and 2 both of unit length), point 1 on a wall if `wall`.
    fn quad_with_corner(angle_deg: f64, wall: bool) -> QuadMesh {
        let a = angle_deg.to_radians();
        // Corner 1 at the origin, corner 2 along +x, corner 0 at the angle
        // from it; corner 3 closes the quad counter-clockwise above.
        let p1 = DVec2::ZERO;
        let p2 = DVec2::new(1.0, 0.0);
        let p0 = DVec2::new(a.cos(), a.sin());
        let p3 = p0 + p2 + DVec2::new(0.0, 0.5);
        let mut tags = vec![PointTag::INTERIOR; 4];
        tags[1].wall = wall;
        QuadMesh {
            points: vec![p0, p1, p2, p3],
            tags,
            quads: vec![[0, 1, 2, 3]],
        }
    }

    #[test]
    fn straight_corners_are_wider_than_160_degrees_at_a_wall_point() {
        let cos = STRAIGHT_CORNER_DEG.to_radians().cos();
        for (angle, wall, straight) in [
            (165.0, true, true),
            (150.0, true, false),
            (165.0, false, false),
            (90.0, true, false),
        ] {
            let m = quad_with_corner(angle, wall);
            let areas = corner_areas(m.corners(0));
            assert!(areas.iter().all(|&a| a > 0.0), "{angle}°: {areas:?}");
            assert_eq!(
                straight_at_wall(&m, 0, cos),
                straight,
                "{angle}° wall {wall}"
            );
        }
    }

    #[test]
    fn the_height_floor_admits_positions_at_half_the_height_or_where_the_point_stands() {
        // A wall point at the origin and its layer point one unit above it.
        let mut m = QuadMesh {
            points: vec![DVec2::ZERO, DVec2::new(0.0, 1.0)],
            tags: vec![PointTag::INTERIOR; 2],
            quads: Vec::new(),
        };
        let floor = HeightFloor::new(&m, 1, vec![0]);
        assert!(floor.of(&m, 0).is_none(), "the old mesh's points are free");
        let keep = floor.of(&m, 1).expect("a layer point");
        assert!(keep(DVec2::new(0.3, 0.5)) && keep(DVec2::new(5.0, 0.6)));
        assert!(!keep(DVec2::new(0.0, 0.49)));
        // Already lower than half (the sweeps moved it): it may stay, not sink.
        m.points[1] = DVec2::new(0.0, 0.3);
        let keep = floor.of(&m, 1).expect("a layer point");
        assert!(keep(DVec2::new(0.1, 0.3)));
        assert!(!keep(DVec2::new(0.0, 0.29)));
    }
}
