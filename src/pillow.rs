//! Pillowing (Mitchell & Tautges 1995): a sheet of quads inserted along the
//! walls. Every wall point v is duplicated into v¹…vᴺ offset into the
//! fluid; the old quads take vᴺ, and each wall edge (a, b) gets the layer
//! quads (aᵏ⁻¹, bᵏ⁻¹, bᵏ, aᵏ). Afterwards no old quad has an edge on a wall,
//! which is why one layer also cleans the dual-contouring quads that had two
//! edges on the same straight wall.
//!
//! Offsets run along the bisector of the two adjacent wall-edge normals with
//! the mitre length d/cos(½·turn) (capped), so a layer keeps its height at
//! corners. At a wall foot (a wall meeting the image frame) the duplicates
//! slide along the frame instead, so the layer ends cleanly on the frame.
//!
//! A concave corner within a few degrees of square can instead get a
//! corner block (`with_corner_blocks`): both wall edges are split at the
//! layer heights next to the corner and the corner is filled with an
//! N × N grid parallel to the walls, whose diagonal is the corner's own
//! mitred stack, so the core sees the same stack top.

use crate::mesh::{PointTag, QuadMesh};
use crate::topology::BoundaryRing;
use glam::DVec2;
use rayon::prelude::*;

/// A boundary edge lies on a wall unless both ends share a frame side.
pub fn is_wall_edge(tags: &[PointTag], a: u32, b: u32) -> bool {
    tags[a as usize].frame & tags[b as usize].frame == 0
}

/// A boundary edge takes layers if it lies on a wall, or on one of the
/// frame sides in `frame_walls` (a bit set of `Side` bits).
pub fn is_layer_edge(tags: &[PointTag], a: u32, b: u32, frame_walls: u8) -> bool {
    let shared = tags[a as usize].frame & tags[b as usize].frame;
    shared == 0 || shared & frame_walls != 0
}

/// Left normal of a→b (into the fluid for a counter-clockwise boundary).
pub fn left_normal(a: DVec2, b: DVec2) -> DVec2 {
    (b - a).perp().normalize_or_zero()
}

/// Where and how far a wall point's duplicates go.
#[derive(Debug, Clone, Copy)]
pub struct Offset {
    /// Unit direction into the fluid.
    pub dir: DVec2,
    /// Length multiplier (mitre at corners, 1 on straight walls).
    pub mitre: f64,
    /// The point is a wall foot; its duplicates stay on the frame.
    pub foot: Option<u8>,
    /// Longest distance the duplicates may go (frame edge share at feet).
    pub cap: f64,
    /// A concave corner that may get a corner block: unit vectors from the
    /// point along its incoming and its outgoing wall edge (see
    /// [`with_corner_blocks`]).
    pub block: Option<[DVec2; 2]>,
}

/// The offsets of the wall points, stored for those points only: a mesh of
/// millions of points has a few thousand on its walls, and a dense
/// `Vec<Option<Offset>>` (96 bytes a point) cost the layer stages more
/// time in memory traffic than their arithmetic.
#[derive(Debug, Clone)]
pub struct WallOffsets {
    /// Per mesh point, its index in `list`; `NO_SLOT` off the walls.
    slot: Vec<u32>,
    /// The wall points' offsets, ascending by point.
    list: Vec<(u32, Offset)>,
    /// The frame sides that take layers too (`Side` bits; 0: none).
    frame_walls: u8,
}

const NO_SLOT: u32 = u32::MAX;

impl WallOffsets {
    fn from_sorted(points: usize, list: Vec<(u32, Offset)>, frame_walls: u8) -> Self {
        let mut slot = vec![NO_SLOT; points];
        for (k, (v, _)) in list.iter().enumerate() {
            slot[*v as usize] = k as u32;
        }
        WallOffsets {
            slot,
            list,
            frame_walls,
        }
    }

    /// Boundary edge a → b takes layers ([`is_layer_edge`] with these
    /// offsets' frame sides).
    pub fn is_layer_edge(&self, tags: &[PointTag], a: u32, b: u32) -> bool {
        is_layer_edge(tags, a, b, self.frame_walls)
    }

    /// The offset of point v, if it stands on a wall edge.
    pub fn get(&self, v: usize) -> Option<&Offset> {
        match self.slot.get(v) {
            Some(&k) if k != NO_SLOT => Some(&self.list[k as usize].1),
            _ => None,
        }
    }

    pub fn is_wall(&self, v: usize) -> bool {
        self.get(v).is_some()
    }

    /// Point v's rank among the wall points (its stack's place in the
    /// pillow's new points), if it stands on a wall edge.
    pub fn rank(&self, v: usize) -> Option<usize> {
        match self.slot.get(v) {
            Some(&k) if k != NO_SLOT => Some(k as usize),
            _ => None,
        }
    }

    /// (point, offset), ascending by point.
    pub fn iter(&self) -> impl Iterator<Item = (usize, &Offset)> + '_ {
        self.list.iter().map(|(v, o)| (*v as usize, o))
    }

    fn iter_mut(&mut self) -> impl Iterator<Item = (usize, &mut Offset)> + '_ {
        self.list.iter_mut().map(|(v, o)| (*v as usize, o))
    }

    fn get_mut(&mut self, v: usize) -> Option<&mut Offset> {
        match self.slot.get(v) {
            Some(&k) if k != NO_SLOT => Some(&mut self.list[k as usize].1),
            _ => None,
        }
    }
}

/// Offsets for all points on wall edges.
pub fn wall_offsets(mesh: &QuadMesh, ring: &BoundaryRing) -> WallOffsets {
    wall_offsets_with(mesh, ring, 0)
}

/// Offsets for all points on the edges that take layers: the walls and
/// the frame sides in `frame_walls` (`Side` bits). Where a layered frame
/// side meets one without layers the point is a foot: its duplicates
/// slide along the side without layers, as a wall's foot does.
pub fn wall_offsets_with(mesh: &QuadMesh, ring: &BoundaryRing, frame_walls: u8) -> WallOffsets {
    let tags = &mesh.tags;
    // Every wall point has a boundary edge: walk the edges, not the points.
    let mut on_boundary: Vec<u32> = ring.edges().map(|[a, _]| a).collect();
    on_boundary.sort_unstable();
    on_boundary.dedup();
    let list = on_boundary
        .into_iter()
        .filter_map(|v| {
            let (p, w) = (ring.prev[v as usize], ring.next[v as usize]);
            let (in_wall, out_wall) = (
                is_layer_edge(tags, p, v, frame_walls),
                is_layer_edge(tags, v, w, frame_walls),
            );
            let pos = |i: u32| mesh.points[i as usize];
            match (in_wall, out_wall) {
                (false, false) => None,
                (true, true) => {
                    let n1 = left_normal(pos(p), pos(v));
                    let n2 = left_normal(pos(v), pos(w));
                    let dir = (n1 + n2).normalize_or(n1);
                    // Exact up to a turn of 151° (a mitre of 4). Capped at
                    // 2 (120°), the stack at the tip of an acute solid
                    // spike stood short of its neighbours', and their layer
                    // faces were highly skew (random blobs, 80 seeds: 2 of
                    // 175 judged runs failed `checkMesh`, 1 with the exact
                    // mitre).
                    let mitre = 1.0 / dir.dot(n1).max(0.25);
                    Some(Offset {
                        dir,
                        mitre,
                        foot: None,
                        cap: f64::INFINITY,
                        block: None,
                    })
                }
                (false, true) => Some(foot_offset(mesh, v, p)),
                (true, false) => Some(foot_offset(mesh, v, w)),
            }
            .map(|o| (v, o))
        })
        .collect();
    WallOffsets::from_sorted(mesh.points.len(), list, frame_walls)
}

fn foot_offset(mesh: &QuadMesh, v: u32, along: u32) -> Offset {
    let d = mesh.points[along as usize] - mesh.points[v as usize];
    let side = mesh.tags[v as usize].frame & mesh.tags[along as usize].frame;
    Offset {
        dir: d.normalize_or_zero(),
        mitre: 1.0,
        foot: Some(side),
        cap: 0.45 * d.length(),
        block: None,
    }
}

/// Leans the stacks beside moderate corners against the corner's own. A
/// mitred corner stack leans half the turn τ off its neighbours' wall
/// normals, and the layer cell between them, whose centre line leans by the
/// mean of its two sides, is τ/4 off square. Leaning the neighbour's stack
/// the other way by τ/4 (with its length stretched so its height stays)
/// leaves that cell and the next one τ/8 each. Only for turns up to
/// `max_turn_deg` (τ/8 within 10° at 75°; at a right angle two cells at
/// 11° would be worse than one at 22°) and neighbours on straight wall
/// (turning under 10°) beside one such corner only.
pub fn with_leaning_neighbours(
    mesh: &QuadMesh,
    ring: &BoundaryRing,
    mut offsets: WallOffsets,
    max_turn_deg: f64,
) -> WallOffsets {
    let turn = |v: u32| crate::topology::turn_deg(mesh, ring, v);
    let plain = |o: Option<&Offset>| o.is_some_and(|o| o.foot.is_none() && o.block.is_none());
    // (neighbour, lean angle), in corner order; a neighbour claimed by two
    // corners does not lean.
    let mut leans: Vec<(u32, f64)> = Vec::new();
    for (c, c_off) in offsets.iter() {
        if !plain(Some(c_off)) {
            continue;
        }
        let t = turn(c as u32);
        if !(15.0..=max_turn_deg).contains(&t) {
            continue;
        }
        for n in [ring.prev[c], ring.next[c]] {
            let n_off = offsets.get(n as usize);
            if !plain(n_off) || turn(n) >= 10.0 {
                continue;
            }
            let n_dir = n_off.map_or(DVec2::ZERO, |o| o.dir);
            leans.push((n, -0.5 * n_dir.angle_to(c_off.dir)));
        }
    }
    // Stable: a lone claim keeps its angle, and the result does not depend
    // on the order the corners were visited in beyond that.
    leans.sort_by_key(|(n, _)| *n);
    for group in leans.chunk_by(|a, b| a.0 == b.0) {
        let [(n, a)] = group else { continue };
        if let Some(o) = offsets.get_mut(*n as usize) {
            o.dir = DVec2::from_angle(*a).rotate(o.dir);
            o.mitre /= a.cos();
        }
    }
    offsets
}

/// Takes the mitre off the stacks of the spike tips `tips` whose
/// neighbours stand next to them (`spike::slide_to_tips`): the three
/// stacks there make a fan, and each layer rounds the tip at its height.
pub fn with_fan_tips(mut offsets: WallOffsets, tips: &[u32]) -> WallOffsets {
    for &t in tips {
        if let Some(o) = offsets.get_mut(t as usize) {
            o.mitre = 1.0;
        }
    }
    offsets
}

/// Marks the concave wall corners whose fluid angle is within
/// `max_off_square_deg` of 90° for a corner block. A mitred stack leaves
/// the two layer cells beside such a corner with one side on the bisector,
/// 26.6° off square for thin cells whatever their height; a block instead
/// splits both wall edges at the layer heights next to the corner and fills
/// the corner with an N × N grid whose lines run parallel to the walls, so
/// every cell there and beside it is square to its wall.
///
/// Corners whose fluid angle is `max_acute_deg` or less get a block too: a
/// mitred stack at the tip of a narrow fluid wedge leaves the two layer
/// cells there as kites whose centres lie far off the line through the
/// face between them (`checkMesh` skewness 4–7), while the block's cells
/// are parallelograms with the wedge's angle.
pub fn with_corner_blocks(
    mesh: &QuadMesh,
    ring: &BoundaryRing,
    mut offsets: WallOffsets,
    max_off_square_deg: f64,
    max_acute_deg: f64,
) -> WallOffsets {
    let pos = |i: u32| mesh.points[i as usize];
    for (v, off) in offsets.iter_mut() {
        if off.foot.is_some() {
            continue;
        }
        let (p, w, c) = (ring.prev[v], ring.next[v], v as u32);
        let (to_p, to_w) = (
            (pos(p) - pos(c)).normalize_or_zero(),
            (pos(w) - pos(c)).normalize_or_zero(),
        );
        // Fluid on the left: a left turn closes the fluid into the corner.
        let left_turn = (pos(c) - pos(p)).perp_dot(pos(w) - pos(c)) > 0.0;
        let fluid_angle = to_p.angle_to(to_w).abs().to_degrees();
        let near_square = (fluid_angle - 90.0).abs() <= max_off_square_deg;
        if left_turn && (near_square || fluid_angle <= max_acute_deg) {
            off.block = Some([to_p, to_w]);
        }
    }
    offsets
}

/// Result of a pillow: the new mesh and, per quad, its layer (0 for the
/// old quads, 1 for the layer on the wall, …).
pub struct Pillowed {
    pub mesh: QuadMesh,
    pub layer: Vec<u32>,
    /// Per new layer quad, the wall edge it stands on ([v, v] for the
    /// cells inside corner point v's block that touch no wall).
    pub wall_edge: Vec<[u32; 2]>,
    /// Per new point (index − old points), the wall point it belongs to.
    pub owner: Vec<u32>,
    /// The corners that hold a block, ascending: with the offsets, they
    /// fix the connectivity (see [`restack`]).
    pub block_corners: Vec<u32>,
}

/// Inserts `distances.len()` layers; `distances` are cumulative offsets
/// from the wall, multiplied per point by `scale[v]`.
pub fn pillow(
    mesh: &QuadMesh,
    ring: &BoundaryRing,
    distances: &[f64],
    scale: &[f64],
    offsets: &WallOffsets,
) -> Pillowed {
    let n_layers = distances.len();
    // Every list is sized for what it will hold before it is filled: grown
    // by doubling, the mesh's arrays held up to twice their size, with the
    // copies they were moved out of, at the run's peak.
    let stacked = offsets.iter().count() * n_layers;
    let first_block_point = (mesh.points.len() + stacked) as u32;
    let blocks = corner_blocks(mesh, ring, distances, scale, offsets, first_block_point);
    let block_points: usize = blocks.iter().map(|b| b.points.len()).sum();
    let new_points = stacked + block_points;
    // The copies of the old mesh are made by rayon, in order: most of
    // their time is the first touch of the new pages, which two threads
    // share (serial, the copies and the quads' renumbering below were half
    // the clean-up layer's time at 4.6M quads).
    let mut points = Vec::with_capacity(mesh.points.len() + new_points);
    points.par_extend(mesh.points.par_iter().copied());
    let mut tags = Vec::with_capacity(mesh.tags.len() + new_points);
    tags.par_extend(mesh.tags.par_iter().copied());
    let mut owner = Vec::with_capacity(new_points);
    // dup[v] = index of v¹ (layers follow consecutively); u32::MAX if none.
    let mut dup: Vec<u32> = rayon::iter::repeat_n(u32::MAX, mesh.points.len()).collect();
    for (v, off) in offsets.iter() {
        dup[v] = points.len() as u32;
        for p in stack(mesh.points[v], off, distances, scale[v]) {
            points.push(p);
            tags.push(match off.foot {
                Some(side) => PointTag {
                    frame: side,
                    wall: false,
                },
                None => PointTag::INTERIOR,
            });
            owner.push(v as u32);
        }
    }
    debug_assert_eq!(points.len() as u32, first_block_point);
    let block_of = |v: u32| {
        blocks
            .binary_search_by_key(&v, |b| b.corner)
            .ok()
            .map(|k| &blocks[k])
    };
    let outer = |v: u32| {
        if dup[v as usize] == u32::MAX {
            v
        } else {
            dup[v as usize] + n_layers as u32 - 1
        }
    };
    let wall_edges = ring
        .edges()
        .filter(|&[a, b]| offsets.is_layer_edge(&mesh.tags, a, b))
        .count();
    let new_quads = (wall_edges + blocks.len() * n_layers) * n_layers;
    let mut quads = Vec::with_capacity(mesh.quads.len() + new_quads);
    quads.par_extend(mesh.quads.par_iter().map(|c| c.map(outer)));
    let mut layer = Vec::with_capacity(quads.capacity());
    layer.par_extend(rayon::iter::repeat_n(0u32, mesh.quads.len()));
    let mut wall_edge = Vec::with_capacity(new_quads);
    let at = |v: u32, k: usize| {
        if k == 0 {
            v
        } else {
            dup[v as usize] + k as u32 - 1
        }
    };
    // Index of grid point (i along the incoming wall, j along the outgoing
    // one) of v's block: the diagonal is v's own stack.
    let block_point = |b: &Block, i: usize, j: usize| -> u32 {
        match (i, j) {
            (0, 0) => b.corner,
            (i, j) if i == j => at(b.corner, i),
            _ => b.first + block_slot(n_layers, i, j),
        }
    };
    for [a, b] in ring.edges() {
        if !offsets.is_layer_edge(&mesh.tags, a, b) {
            continue;
        }
        // The edge's ends inside a block stand on the block's outer column.
        let start = |k: usize| match block_of(a) {
            Some(bl) => block_point(bl, k, n_layers),
            None => at(a, k),
        };
        let end = |k: usize| match block_of(b) {
            Some(bl) => block_point(bl, n_layers, k),
            None => at(b, k),
        };
        let (wall_a, wall_b) = (start(0), end(0));
        for k in 1..=n_layers {
            quads.push([start(k - 1), end(k - 1), end(k), start(k)]);
            layer.push(k as u32);
            wall_edge.push([wall_a, wall_b]);
        }
    }
    for bl in &blocks {
        let n = n_layers;
        for i in 1..=n {
            for j in 1..=n {
                let cell = [
                    block_point(bl, i, j - 1),
                    block_point(bl, i - 1, j - 1),
                    block_point(bl, i - 1, j),
                    block_point(bl, i, j),
                ];
                // On the incoming wall (j = 1) the wall edge runs from
                // (i, 0) to (i − 1, 0): corners 0 → 1 as for every layer
                // quad. On the outgoing wall (i = 1) it runs (0, j − 1) →
                // (0, j): corners 1 → 2, so the quad is turned by one.
                let (cell, edge) = if j == 1 {
                    (cell, [cell[0], cell[1]])
                } else if i == 1 {
                    ([cell[1], cell[2], cell[3], cell[0]], [cell[1], cell[2]])
                } else {
                    (cell, [bl.corner, bl.corner])
                };
                quads.push(cell);
                layer.push(i.min(j) as u32);
                wall_edge.push(edge);
            }
        }
    }
    let block_corners = blocks.iter().map(|b| b.corner).collect();
    for bl in blocks {
        owner.extend(std::iter::repeat_n(bl.corner, bl.points.len()));
        points.extend(bl.points);
        tags.extend(bl.tags);
    }
    Pillowed {
        mesh: QuadMesh {
            points,
            tags,
            quads,
        },
        layer,
        wall_edge,
        owner,
        block_corners,
    }
}

/// The points of v's stack, from the wall out: `distances` scaled by
/// `scale_v`, compressed to fit the offset's cap, along its direction.
fn stack(at: DVec2, off: &Offset, distances: &[f64], scale_v: f64) -> impl Iterator<Item = DVec2> {
    let total = distances.last().copied().unwrap_or(0.0) * off.mitre * scale_v;
    let shrink = if total > off.cap {
        off.cap / total
    } else {
        1.0
    };
    let (dir, mitre) = (off.dir, off.mitre);
    squeezed(distances, scale_v * shrink)
        .into_iter()
        .map(move |d| at + dir * (d * mitre))
}

/// Moves the stacks of `out`, the pillow of `mesh` with these `distances`
/// and `offsets`, to the new `scale`, in place: the same points as a new
/// pillow, without rebuilding the mesh. The connectivity depends on the
/// scale only through the corner blocks (a stack compressed enough gives
/// its corner room for one): when the corners that hold a block are not
/// those of `out`, false, and `out` is left as it was.
pub fn restack(
    out: &mut Pillowed,
    mesh: &QuadMesh,
    ring: &BoundaryRing,
    distances: &[f64],
    scale: &[f64],
    offsets: &WallOffsets,
) -> bool {
    let stacked = offsets.iter().count() * distances.len();
    let first_block_point = (mesh.points.len() + stacked) as u32;
    let blocks = corner_blocks(mesh, ring, distances, scale, offsets, first_block_point);
    if !blocks
        .iter()
        .map(|b| b.corner)
        .eq(out.block_corners.iter().copied())
    {
        return false;
    }
    let mut next = mesh.points.len();
    for (v, off) in offsets.iter() {
        for p in stack(mesh.points[v], off, distances, scale[v]) {
            out.mesh.points[next] = p;
            next += 1;
        }
    }
    for bl in blocks {
        out.mesh.points[next..next + bl.points.len()].copy_from_slice(&bl.points);
        next += bl.points.len();
    }
    true
}

/// The grid of one concave corner's block: its (N + 1)² points but the
/// corner and the diagonal (the wall point and its own stack), from
/// `first` in row-major order (see [`block_slot`]).
struct Block {
    corner: u32,
    first: u32,
    points: Vec<DVec2>,
    tags: Vec<PointTag>,
}

/// The cumulative layer offsets of a stack compressed to `factor` of its
/// height: the first layer keeps its height and the others share the rest
/// at a common growth ratio (solved by bisection), so the y+ at the wall
/// stays what was sized for; when even that leaves the others less than
/// half the first layer's height each, every layer is scaled alike.
pub fn squeezed(distances: &[f64], factor: f64) -> Vec<f64> {
    let n = distances.len();
    let uniform = || distances.iter().map(|d| d * factor).collect();
    if factor >= 1.0 || n < 2 {
        return uniform();
    }
    let (first, target) = (distances[0], distances[n - 1] * factor);
    if target < first * (1.0 + 0.5 * (n - 1) as f64) {
        return uniform();
    }
    let height = |g: f64| first * (0..n).map(|k| g.powi(k as i32)).sum::<f64>();
    let (mut lo, mut hi) = (0.0, 1.0);
    while height(hi) < target {
        hi *= 2.0;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if height(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let g = 0.5 * (lo + hi);
    let mut sum = 0.0;
    (0..n)
        .map(|k| {
            sum += first * g.powi(k as i32);
            sum
        })
        .collect()
}

/// A corner block needs its wall edges this many times its reach.
const BLOCK_ROOM: f64 = 1.3;

/// Position of grid point (i, j), i ≠ j, among a block's points: row-major
/// with the diagonal left out.
fn block_slot(n: usize, i: usize, j: usize) -> u32 {
    (i * (n + 1) + j - i - usize::from(j > i)) as u32
}

/// The blocks of the marked concave corners whose wall edges are long
/// enough: the block reaches `H_N / sin φ` along each wall (φ the fluid
/// angle), and each edge must be `BLOCK_ROOM` times that (plus the next
/// point's own block's reach) long. Their points are numbered from
/// `first_point`, after all stacks. Ascending by corner point.
fn corner_blocks(
    mesh: &QuadMesh,
    ring: &BoundaryRing,
    distances: &[f64],
    scale: &[f64],
    offsets: &WallOffsets,
    first_point: u32,
) -> Vec<Block> {
    let n = distances.len();
    let total = distances.last().copied().unwrap_or(0.0);
    let pos = |i: u32| mesh.points[i as usize];
    let reach = |v: usize| -> Option<f64> {
        let [to_p, to_w] = offsets.get(v)?.block?;
        let sin = to_p.perp_dot(to_w).abs();
        (sin > 0.5).then(|| total * scale[v] / sin)
    };
    let mut next = first_point;
    // Only marked corners can hold a block: walk those, not every point.
    let marked = offsets
        .iter()
        .filter(|(_, o)| o.block.is_some())
        .map(|(v, _)| v);
    marked
        .filter_map(|v| {
            let r = reach(v)?;
            let (p, w) = (ring.prev[v], ring.next[v]);
            // The wall cell left between the block and the next wall point
            // (or its block) keeps at least 30 % of the block's reach.
            let clear = |o: u32| {
                let len = pos(o).distance(pos(v as u32));
                len >= BLOCK_ROOM * (r + reach(o as usize).unwrap_or(0.0))
            };
            if !(clear(p) && clear(w)) {
                return None;
            }
            let [to_p, to_w] = offsets.get(v)?.block?;
            let sin = to_p.perp_dot(to_w).abs();
            let at = squeezed(distances, scale[v]);
            let coord = |k: usize| if k == 0 { 0.0 } else { at[k - 1] / sin };
            let base = pos(v as u32);
            // A block's points on its walls lie on the corner's wall edges:
            // on a contour (a wall point) or on a layered frame side.
            let on_edge = |o: u32| match mesh.tags[o as usize].frame & mesh.tags[v].frame {
                0 => PointTag {
                    frame: 0,
                    wall: true,
                },
                side => PointTag {
                    frame: side,
                    wall: false,
                },
            };
            let mut points = Vec::with_capacity((n + 1) * (n + 1));
            let mut tags = Vec::with_capacity((n + 1) * (n + 1));
            for i in 0..=n {
                for j in (0..=n).filter(|&j| j != i) {
                    // Distance from the incoming wall runs along the
                    // outgoing one, and the other way round.
                    points.push(base + to_p * coord(i) + to_w * coord(j));
                    tags.push(match (i, j) {
                        (_, 0) => on_edge(p),
                        (0, _) => on_edge(w),
                        _ => PointTag::INTERIOR,
                    });
                }
            }
            let first = next;
            next += points.len() as u32;
            Some(Block {
                corner: v as u32,
                first,
                points,
                tags,
            })
        })
        .collect()
}
