//! Stage 7 — extension to the ambient domain (paper §Extension).
//!
//! The drawing's frame is usually far too tight for a wind simulation: the
//! Reichstag's image ends 10 m behind the building, where its wake is
//! strongest, and an outlet there takes in backflow. This stage grows the
//! mesh outwards from the frame in structured blocks:
//!
//! - each extended side gets a block of rectangles: every frame point on
//!   that side is carried outwards through the same layers, so the block
//!   matches the frame's points one to one (conforming, no hanging node);
//! - the layers start at the frame's own edge length on that side and grow
//!   geometrically with a ratio of at most `max_ratio`, solved so that the
//!   last layer ends exactly at the extent asked for;
//! - where two extended sides meet, a corner block is the tensor product of
//!   the two sides' layers.
//!
//! Every new cell is a rectangle (skew 90°, scaled Jacobian 1). Extents are
//! measured from the solids' bounding box — upstream from its left face,
//! downstream from its right face, above from its top — in metres or in
//! building heights H (the tallest solid point above the frame's bottom),
//! after the building-CFD guides (COST 732, AIJ): 5H upstream, 15H
//! downstream, 5H above. The flow runs from left to right. A side whose
//! patch is a wall (the ground) is never extended; the blocks beside it
//! continue its line, so the ground runs the full length of the domain.

use crate::mesh::{PointTag, QuadMesh, Side};
use crate::topology::BoundaryRing;
use crate::ArchmeshError;
use glam::DVec2;
use rayon::prelude::*;

/// How far a side goes out.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum Extent {
    /// Not extended.
    None,
    /// Metres beyond the solids' bounding box.
    Metres(f64),
    /// Multiples of the building height H beyond the solids' bounding box.
    Heights(f64),
}

/// Options of stage 7.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ExtendOptions {
    /// Left (inlet) side. Default 5H.
    pub upstream: Extent,
    /// Right (outlet) side. Default 15H.
    pub downstream: Extent,
    /// Top side, beyond the tallest solid. Default 5H.
    pub above: Extent,
    /// Bottom side. Default none (the ground).
    pub below: Extent,
    /// Largest ratio of consecutive layer thicknesses. Default 1.2.
    pub max_ratio: f64,
    /// Refuse an extension that would take the mesh past this many cells
    /// (the run's `max_cells`). Default 20 million.
    pub max_cells: u64,
}

impl Default for ExtendOptions {
    fn default() -> Self {
        ExtendOptions {
            upstream: Extent::Heights(5.0),
            downstream: Extent::Heights(15.0),
            above: Extent::Heights(5.0),
            below: Extent::None,
            max_ratio: 1.2,
            max_cells: crate::estimate::DEFAULT_MAX_CELLS,
        }
    }
}

/// What one side got.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SideExtension {
    pub side: Side,
    /// Distance added beyond the image frame, m.
    pub distance: f64,
    pub layers: usize,
    /// First layer thickness, m (the frame's mean edge length on this side).
    pub first: f64,
    /// Ratio of consecutive layer thicknesses.
    pub ratio: f64,
    /// The bound the layers stop growing at, m (the equal layers after the
    /// graded ones are at most this thick; see [`capped`]); absent when no
    /// graded layer passes it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub capped_at: Option<f64>,
}

/// Diagnostics of stage 7.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ExtendReport {
    /// Building height H, m (None without solids).
    pub building_height: Option<f64>,
    /// The image frame [xmin, ymin, xmax, ymax], m.
    pub frame: [f64; 4],
    /// The extended domain [xmin, ymin, xmax, ymax], m.
    pub domain: [f64; 4],
    pub sides: Vec<SideExtension>,
    pub cells_added: usize,
}

/// Frame and solids' boxes, and H.
struct Boxes {
    frame: [f64; 4],
    solids: Option<[f64; 4]>,
}

fn boxes(mesh: &QuadMesh) -> Boxes {
    // Fixed chunks, each folded in order, then the chunks in order: the
    // bounds do not depend on the thread count, not even in the sign of a
    // zero (the one thing the grouping of a minimum could choose).
    const CHUNK: usize = 1 << 16;
    let chunk_boxes: Vec<Boxes> = mesh
        .points
        .par_chunks(CHUNK)
        .zip(mesh.tags.par_chunks(CHUNK))
        .map(|(points, tags)| {
            let mut b = Boxes::EMPTY;
            for (p, t) in points.iter().zip(tags) {
                b.grow(*p, t.wall);
            }
            b
        })
        .collect();
    let mut all = Boxes::EMPTY;
    for b in &chunk_boxes {
        grow_box(&mut all.frame, b.frame);
        if let Some(s) = b.solids {
            grow_box(all.solids.get_or_insert(NO_BOX), s);
        }
    }
    all
}

/// The empty bounding box: every point grows it.
const NO_BOX: [f64; 4] = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];

impl Boxes {
    const EMPTY: Boxes = Boxes {
        frame: NO_BOX,
        solids: None,
    };

    fn grow(&mut self, p: DVec2, wall: bool) {
        grow(&mut self.frame, p);
        if wall {
            grow(self.solids.get_or_insert(NO_BOX), p);
        }
    }
}

/// `b` grown to hold the box `o`.
fn grow_box(b: &mut [f64; 4], o: [f64; 4]) {
    *b = [
        b[0].min(o[0]),
        b[1].min(o[1]),
        b[2].max(o[2]),
        b[3].max(o[3]),
    ];
}

fn grow(b: &mut [f64; 4], p: DVec2) {
    *b = [b[0].min(p.x), b[1].min(p.y), b[2].max(p.x), b[3].max(p.y)];
}

/// Distance beyond the frame for one side (≤ 0: nothing to add).
fn side_distance(
    side: Side,
    extent: Extent,
    b: &Boxes,
    height: Option<f64>,
) -> Result<f64, ArchmeshError> {
    let reach = match extent {
        Extent::None => return Ok(0.0),
        Extent::Metres(m) => m,
        Extent::Heights(k) => {
            k * height.ok_or_else(|| {
                ArchmeshError::Option {
            key: "extension".into(),
            why: "extents in building heights (H) need a solid in the drawing; give them in metres in the case file's [extension], or leave the extension out (--no-extend)"
                .into(),
        }
            })?
        }
    };
    if !reach.is_finite() {
        return Err(ArchmeshError::Option {
            key: format!("extension.{}", extent_key(side)),
            why: "comes to more metres than a number holds; shorten the extent".into(),
        });
    }
    let f = b.frame;
    let s = b.solids.unwrap_or(f);
    Ok(match side {
        Side::Left => reach - (s[0] - f[0]),
        Side::Bottom => reach - (s[1] - f[1]),
        Side::Right => reach - (f[2] - s[2]),
        Side::Top => reach - (f[3] - s[3]),
    })
}

/// Cumulative layer offsets d₁ … dₙ = `distance`, starting near `first`
/// and growing by a ratio r ≤ `max_ratio`; returns (offsets, first, r).
pub fn grading(first: f64, distance: f64, max_ratio: f64) -> (Vec<f64>, f64, f64) {
    if distance <= 0.0 {
        return (Vec::new(), 0.0, 1.0);
    }
    let sum = |r: f64, n: usize| {
        if (r - 1.0).abs() < 1e-12 {
            first * n as f64
        } else {
            first * (r.powi(n as i32) - 1.0) / (r - 1.0)
        }
    };
    // Fewest layers that reach the distance at the largest ratio.
    let mut n = 1usize;
    while sum(max_ratio, n) < distance && n < MAX_LAYERS {
        n += 1;
    }
    let (first, r) = if sum(1.0, n) >= distance {
        // Short extensions: n equal layers.
        (distance / n as f64, 1.0)
    } else {
        let (mut lo, mut hi) = (1.0, max_ratio);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if sum(mid, n) < distance {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        (first, 0.5 * (lo + hi))
    };
    let mut d = Vec::with_capacity(n);
    let (mut at, mut h) = (0.0, first);
    for _ in 0..n {
        at += h;
        d.push(at);
        h *= r;
    }
    // The last offset is the extent itself, not a rounding of it.
    if let Some(last) = d.last_mut() {
        *last = distance;
    }
    (d, first, r)
}

/// The longest a block's cell may be against the thinnest row (or column)
/// it carries out from the frame, or meets in a corner block. Graded on
/// with a ratio of 1.2 out to 15H, the Reichstag's 0.1 m frame cells grew
/// into 116 m columns, 1149 times their height, past `checkMesh`'s
/// aspect-ratio limit of 1000; a ground's first layers (millimetres high)
/// carried up the inlet need the cap far sooner.
pub const MAX_BLOCK_ASPECT: f64 = 500.0;

/// `offsets` (cumulative, from [`grading`]) with no layer thicker than
/// `cap`: the graded layers up to the first one that would be, then the
/// rest of the distance in equal layers of at most `cap`, as few as
/// reach. Where the last graded layer would be more than `max_ratio` times
/// an equal one, graded layers are given up to the equal ones until it is
/// not, so no two neighbours differ by more than `max_ratio`. Unchanged,
/// with None, when no layer passes the cap; else `Some(cap)`, the bound
/// (the equal layers are at most that thick).
pub fn capped(offsets: Vec<f64>, cap: f64, max_ratio: f64) -> (Vec<f64>, Option<f64>) {
    let Some(cut) = CapCut::of(&offsets, cap, max_ratio) else {
        return (offsets, None);
    };
    let distance = offsets.last().copied().unwrap_or(0.0);
    let from = cut.start(&offsets);
    let mut out = offsets[..cut.kept].to_vec();
    out.extend((1..=cut.equal as usize).map(|i| from + cut.thickness * i as f64));
    // The last offset is the extent itself, not a rounding of it.
    if let Some(last) = out.last_mut() {
        *last = distance;
    }
    (out, Some(cap))
}

/// How many layers [`capped`] would make of `offsets`, counted without
/// listing them (a float: an absurd extent must be refused, not allocated).
pub fn capped_len(offsets: &[f64], cap: f64, max_ratio: f64) -> f64 {
    CapCut::of(offsets, cap, max_ratio).map_or(offsets.len() as f64, |c| c.kept as f64 + c.equal)
}

/// The thinnest layer [`capped`] would make of `offsets`.
fn capped_thinnest(offsets: &[f64], cap: f64, max_ratio: f64) -> f64 {
    let Some(cut) = CapCut::of(offsets, cap, max_ratio) else {
        return thicknesses(offsets).fold(f64::INFINITY, f64::min);
    };
    thicknesses(&offsets[..cut.kept]).fold(cut.thickness, f64::min)
}

/// Where [`capped`] cuts graded offsets: the graded layers it keeps, then
/// `equal` layers of `thickness` each to the distance.
struct CapCut {
    kept: usize,
    equal: f64,
    thickness: f64,
}

impl CapCut {
    /// None when no layer is thicker than `cap`.
    fn of(offsets: &[f64], cap: f64, max_ratio: f64) -> Option<CapCut> {
        let thickness = |k: usize| offsets[k] - if k == 0 { 0.0 } else { offsets[k - 1] };
        let mut kept = (0..offsets.len()).find(|&k| thickness(k) > cap)?;
        let distance = offsets.last().copied().unwrap_or(0.0);
        let equal = |kept: usize| {
            let rest = distance - if kept == 0 { 0.0 } else { offsets[kept - 1] };
            let n = (rest / cap).ceil().max(1.0);
            CapCut {
                kept,
                equal: n,
                thickness: rest / n,
            }
        };
        while kept > 0 && thickness(kept - 1) > max_ratio * equal(kept).thickness {
            kept -= 1;
        }
        Some(equal(kept))
    }

    /// The offset the equal layers start from.
    fn start(&self, offsets: &[f64]) -> f64 {
        if self.kept == 0 {
            0.0
        } else {
            offsets[self.kept - 1]
        }
    }
}

/// More layers than this on a side is a typo in the extents.
const MAX_LAYERS: usize = 10_000;

/// The frame points on `side`, ordered along it (bottom→top, left→right),
/// checked to be one unbroken chain of frame edges from corner to corner.
fn side_chain(mesh: &QuadMesh, ring: &BoundaryRing, side: Side) -> Result<Vec<u32>, ArchmeshError> {
    let vertical = matches!(side, Side::Left | Side::Right);
    let mut chain: Vec<u32> = (0..mesh.points.len() as u32)
        .filter(|&v| mesh.tags[v as usize].on_side(side))
        .collect();
    let along = |v: u32| {
        let p = mesh.points[v as usize];
        if vertical {
            p.y
        } else {
            p.x
        }
    };
    chain.sort_by(|&a, &b| along(a).total_cmp(&along(b)).then(a.cmp(&b)));
    // The chain must run from corner to corner: a solid that reaches the
    // side at its end leaves the chain short of the corner, and the foot
    // need not be tagged as a wall there (found by fuzzing).
    let (low, high) = ends(side);
    let reaches =
        |v: Option<&u32>, end: Side| v.is_some_and(|&v| mesh.tags[v as usize].on_side(end));
    for (v, end) in [(chain.first(), low), (chain.last(), high)] {
        if !reaches(v, end) {
            let p = v.map_or(DVec2::ZERO, |&v| mesh.points[v as usize]);
            return Err(ArchmeshError::Geometry(format!(
                "a solid touches the {side:?} side of the image near ({:.3}, {:.3}) m, so the fluid does not reach its {end:?} corner; that side cannot be extended: leave a margin of fluid in the drawing, or set its extent to 0 in [extension] (or --no-extend)",
                p.x, p.y
            )));
        }
    }
    for w in chain.windows(2) {
        let (a, b) = (w[0], w[1]);
        let joined = ring.next[a as usize] == b || ring.next[b as usize] == a;
        if !joined || mesh.tags[a as usize].wall || mesh.tags[b as usize].wall {
            let p = mesh.points[a as usize];
            return Err(ArchmeshError::Geometry(format!(
                "a solid touches the {side:?} side of the image at ({:.3}, {:.3}) m; that side cannot be extended: leave a margin of fluid in the drawing, or set its extent to 0 in [extension] (or --no-extend)",
                p.x, p.y
            )));
        }
    }
    Ok(chain)
}

/// Grows `mesh` (metres) out to the extents; the old quads and points keep
/// their indices, new ones follow.
pub fn extend(
    mesh: &QuadMesh,
    opts: &ExtendOptions,
    wall_sides: &[Side],
) -> Result<(QuadMesh, ExtendReport), ArchmeshError> {
    extend_owned(mesh.clone(), opts, wall_sides)
}

/// [`extend`], growing the given mesh itself instead of a copy.
pub fn extend_owned(
    mesh: QuadMesh,
    opts: &ExtendOptions,
    wall_sides: &[Side],
) -> Result<(QuadMesh, ExtendReport), ArchmeshError> {
    let ring = BoundaryRing::new(&mesh);
    extend_owned_with(mesh, &ring, opts, wall_sides)
}

/// [`extend_owned`] with the mesh's boundary ring at hand (the run builds
/// it once for the preview and the extension).
pub fn extend_owned_with(
    mesh: QuadMesh,
    ring: &BoundaryRing,
    opts: &ExtendOptions,
    wall_sides: &[Side],
) -> Result<(QuadMesh, ExtendReport), ArchmeshError> {
    check(opts)?;
    let b = boxes(&mesh);
    let height = b.solids.map(|s| s[3] - b.frame[1]);
    let extents = [
        (Side::Left, opts.upstream),
        (Side::Right, opts.downstream),
        (Side::Bottom, opts.below),
        (Side::Top, opts.above),
    ];
    // Each extended side's chain and graded layers, and the most its
    // layers may be thick: 500 times its own thinnest row.
    let mut plans: [Option<Plan>; 4] = [None, None, None, None];
    for (k, (side, extent)) in extents.into_iter().enumerate() {
        let distance = side_distance(side, extent, &b, height)?;
        if distance <= 0.0 {
            continue;
        }
        if wall_sides.contains(&side) {
            return Err(ArchmeshError::Option {
                key: format!("extension.{}", extent_key(side)),
                why: format!(
                    "the {side:?} side is a wall (the ground) and is not extended; set it to 0"
                ),
            });
        }
        let chain = side_chain(&mesh, ring, side)?;
        let rows = ChainRows::of(&mesh, &chain);
        let (graded, first, ratio) = grading(rows.mean, distance, opts.max_ratio);
        let (thinnest_row, longest_row) = (rows.shortest, rows.longest);
        let thinnest_layer = thicknesses(&graded).fold(f64::INFINITY, f64::min);
        if longest_row > MAX_BLOCK_ASPECT * thinnest_layer {
            // An extent just beyond the frame: a sliver of a layer.
            return Err(ArchmeshError::Option {
                key: format!("extension.{}", extent_key(side)),
                why: format!(
                    "reaches {distance:.3e} m beyond the frame, so its cells would be {:.0} times longer than wide; set it to 0, or to at least {:.3e} m beyond the frame",
                    longest_row / thinnest_layer,
                    longest_row / MAX_BLOCK_ASPECT
                ),
            });
        }
        plans[k] = Some(Plan {
            side,
            distance,
            chain,
            graded,
            first,
            ratio,
            cap: MAX_BLOCK_ASPECT * thinnest_row,
        });
    }
    for plan in plans.iter().flatten() {
        refuse_too_many_layers(plan, opts.max_ratio)?;
    }
    cap_at_corners(&mut plans, opts.max_ratio);
    let mut blocks: [Option<SideBlock>; 4] = [None, None, None, None];
    let mut sides = Vec::new();
    for (k, plan) in plans.into_iter().enumerate() {
        let Some(plan) = plan else { continue };
        refuse_too_many_layers(&plan, opts.max_ratio)?;
        let (offsets, capped_at) = capped(plan.graded, plan.cap, opts.max_ratio);
        let side = plan.side;
        sides.push(SideExtension {
            side,
            distance: plan.distance,
            layers: offsets.len(),
            first: plan.first,
            ratio: plan.ratio,
            capped_at,
        });
        blocks[k] = Some(SideBlock {
            chain: plan.chain,
            offsets,
        });
    }
    refuse_too_many_cells(mesh.quads.len(), &blocks, opts.max_cells)?;
    let mut out = mesh;
    let ext_bits = sides.iter().fold(0u8, |m, s| m | s.side.bit());
    out.tags.par_iter_mut().for_each(|t| t.frame &= !ext_bits);
    let old_quads = out.quads.len();
    let columns = build_side_blocks(&mut out, &blocks, b.frame, ext_bits);
    build_corner_blocks(&mut out, &blocks, &columns);
    // The blocks were pushed onto the drawn mesh's lists, which doubled as
    // they grew: at 0.6M quads 7 MB each of points and quads held for
    // nothing until the files were written.
    out.points.shrink_to_fit();
    out.tags.shrink_to_fit();
    out.quads.shrink_to_fit();
    let report = ExtendReport {
        building_height: height,
        frame: b.frame,
        domain: boxes(&out).frame,
        cells_added: out.quads.len() - old_quads,
        sides,
    };
    Ok((out, report))
}

/// Refuses a side whose capped layers would be more than [`MAX_LAYERS`],
/// counted before any is listed.
fn refuse_too_many_layers(plan: &Plan, max_ratio: f64) -> Result<(), ArchmeshError> {
    let layers = capped_len(&plan.graded, plan.cap, max_ratio);
    if layers <= MAX_LAYERS as f64 {
        return Ok(());
    }
    Err(ArchmeshError::Option {
        key: format!("extension.{}", extent_key(plan.side)),
        why: format!(
            "its cells may be at most {:.3e} m thick ({MAX_BLOCK_ASPECT} times the thinnest row or column they meet: a first layer on the ground, or a corner block's), so {:.4e} m takes {layers:.4e} layers, more than {MAX_LAYERS}; shorten the extent, or thicken the first layer",
            plan.cap, plan.distance
        ),
    })
}

/// One extended side before its blocks are built.
struct Plan {
    side: Side,
    distance: f64,
    chain: Vec<u32>,
    /// Cumulative offsets from [`grading`].
    graded: Vec<f64>,
    first: f64,
    ratio: f64,
    /// The thickest its layers may be.
    cap: f64,
}

/// Lowers each side's cap to 500 times the thinnest layer of each
/// extended side it shares a corner block with: a corner cell is one
/// side's layer wide and the other's high, so a side capped at thin rows
/// (a ground's first layers carried up the inlet) beside one graded out to
/// 15H would make corner cells far longer than the cap.
fn cap_at_corners(plans: &mut [Option<Plan>; 4], max_ratio: f64) {
    let thinnest: Vec<Option<f64>> = plans
        .iter()
        .map(|p| {
            p.as_ref()
                .map(|p| capped_thinnest(&p.graded, p.cap, max_ratio))
        })
        .collect();
    for (k, plan) in plans.iter_mut().enumerate() {
        let Some(plan) = plan else { continue };
        let (low, high) = ends(plan.side);
        for across in [low, high] {
            if let Some(t) = thinnest[side_index(across)] {
                plan.cap = plan.cap.min(MAX_BLOCK_ASPECT * t);
            }
        }
        debug_assert_eq!(SIDES[k], plan.side);
    }
}

/// The layer thicknesses of cumulative `offsets`.
fn thicknesses(offsets: &[f64]) -> impl Iterator<Item = f64> + '_ {
    offsets
        .iter()
        .scan(0.0, |at, &d| Some(d - std::mem::replace(at, d)))
}

/// Refuses, before any block is built, an extension that would take the
/// mesh past `max_cells`: with layers on the ground, the blocks' cells are
/// capped at 500 first-layer heights, so their count grows as the first
/// layer thins (the Reichstag case: 33,215 cells at y+ 30, 508,095 at y+ 1).
fn refuse_too_many_cells(
    cells: usize,
    blocks: &[Option<SideBlock>; 4],
    max_cells: u64,
) -> Result<(), ArchmeshError> {
    let layers = |s: Side| {
        blocks[side_index(s)]
            .as_ref()
            .map_or(0, |b| b.offsets.len())
    };
    let sides: usize = blocks
        .iter()
        .flatten()
        .map(|b| (b.chain.len() - 1) * b.offsets.len())
        .sum();
    let corners: usize = [Side::Left, Side::Right]
        .iter()
        .flat_map(|&v| [Side::Bottom, Side::Top].map(|h| layers(v) * layers(h)))
        .sum();
    let total = (cells + sides + corners) as u64;
    if total <= max_cells {
        return Ok(());
    }
    Err(ArchmeshError::Option {
        key: "max_cells".into(),
        why: format!(
            "the extension would take the mesh to {total} cells ({} added), more than {max_cells}; shorten the extents, thicken the first layer (with layers on the ground its cells are at most {MAX_BLOCK_ASPECT} first layers long) or raise --max-cells",
            sides + corners
        ),
    })
}

fn extent_key(side: Side) -> &'static str {
    match side {
        Side::Left => "upstream",
        Side::Right => "downstream",
        Side::Bottom => "below",
        Side::Top => "above",
    }
}

fn check(opts: &ExtendOptions) -> Result<(), ArchmeshError> {
    if !(opts.max_ratio.is_finite() && opts.max_ratio > 1.0 && opts.max_ratio <= 2.0) {
        return Err(ArchmeshError::Option {
            key: "extension.max_ratio".into(),
            why: format!("{} must be in (1, 2]", opts.max_ratio),
        });
    }
    for (side, e) in [
        (Side::Left, opts.upstream),
        (Side::Right, opts.downstream),
        (Side::Bottom, opts.below),
        (Side::Top, opts.above),
    ] {
        let v = match e {
            Extent::None => continue,
            Extent::Metres(v) | Extent::Heights(v) => v,
        };
        if !(v.is_finite() && v >= 0.0) {
            return Err(ArchmeshError::Option {
                key: format!("extension.{}", extent_key(side)),
                why: format!("{v} must be a finite distance ≥ 0 (metres, or \"<k>H\")"),
            });
        }
    }
    Ok(())
}

/// The edge lengths along a side's frame chain: the rows (or columns) its
/// block carries out.
struct ChainRows {
    shortest: f64,
    longest: f64,
    mean: f64,
}

impl ChainRows {
    fn of(mesh: &QuadMesh, chain: &[u32]) -> Self {
        let (mut shortest, mut longest, mut total) = (f64::INFINITY, 0.0f64, 0.0);
        for w in chain.windows(2) {
            let e = mesh.points[w[0] as usize].distance(mesh.points[w[1] as usize]);
            shortest = shortest.min(e);
            longest = longest.max(e);
            total += e;
        }
        ChainRows {
            shortest,
            longest,
            mean: total / (chain.len().max(2) - 1) as f64,
        }
    }
}

/// One extended side: its frame chain and layer offsets.
struct SideBlock {
    chain: Vec<u32>,
    offsets: Vec<f64>,
}

/// Outward unit direction of a side.
fn outward(side: Side) -> DVec2 {
    match side {
        Side::Left => DVec2::NEG_X,
        Side::Right => DVec2::X,
        Side::Bottom => DVec2::NEG_Y,
        Side::Top => DVec2::Y,
    }
}

const SIDES: [Side; 4] = [Side::Left, Side::Right, Side::Bottom, Side::Top];

fn push_point(mesh: &mut QuadMesh, p: DVec2, frame: u8) -> u32 {
    mesh.points.push(p);
    mesh.tags.push(PointTag { frame, wall: false });
    (mesh.points.len() - 1) as u32
}

/// Adds the quad (a, b, c, d) counter-clockwise, whatever the order given.
fn push_quad(mesh: &mut QuadMesh, q: [u32; 4]) {
    let p = q.map(|v| mesh.points[v as usize]);
    let area = (p[2] - p[0]).perp_dot(p[3] - p[1]);
    mesh.quads.push(if area > 0.0 {
        q
    } else {
        [q[0], q[3], q[2], q[1]]
    });
}

/// Per side, its block's two end columns (at the low and the high end of
/// the chain): the frame corner, then the point of every layer.
type EndColumns = [[Vec<u32>; 2]; 4];

fn build_side_blocks(
    mesh: &mut QuadMesh,
    blocks: &[Option<SideBlock>; 4],
    frame: [f64; 4],
    ext: u8,
) -> EndColumns {
    let mut ends_out: EndColumns = Default::default();
    for (k, block) in blocks.iter().enumerate() {
        let Some(block) = block else { continue };
        let side = SIDES[k];
        let (low, high) = ends(side);
        let n = block.offsets.len();
        let last = block.chain.len() - 1;
        // grid[j][i]: chain point j after i layers (i = 0: the frame).
        let mut grid: Vec<Vec<u32>> = Vec::with_capacity(block.chain.len());
        for (j, &v) in block.chain.iter().enumerate() {
            let base = mesh.points[v as usize];
            let mut col = vec![v];
            for (i, &d) in block.offsets.iter().enumerate() {
                let mut bits = 0u8;
                if i + 1 == n {
                    bits |= side.bit();
                }
                // The chain's end points lie on the neighbouring sides'
                // lines; where those are not extended, the new points stay
                // on them (the ground continues under the block).
                if j == 0 && ext & low.bit() == 0 {
                    bits |= low.bit();
                }
                if j == last && ext & high.bit() == 0 {
                    bits |= high.bit();
                }
                col.push(push_point(mesh, offset_point(base, side, frame, d), bits));
            }
            grid.push(col);
        }
        for j in 0..last {
            for i in 0..n {
                push_quad(
                    mesh,
                    [
                        grid[j][i],
                        grid[j + 1][i],
                        grid[j + 1][i + 1],
                        grid[j][i + 1],
                    ],
                );
            }
        }
        ends_out[k] = [grid[0].clone(), grid[last].clone()];
    }
    ends_out
}

/// `base` carried `d` outwards from `side`, on the exact offset line.
fn offset_point(base: DVec2, side: Side, frame: [f64; 4], d: f64) -> DVec2 {
    match side {
        Side::Left => DVec2::new(frame[0] - d, base.y),
        Side::Right => DVec2::new(frame[2] + d, base.y),
        Side::Bottom => DVec2::new(base.x, frame[1] - d),
        Side::Top => DVec2::new(base.x, frame[3] + d),
    }
}

/// The sides at the low and the high end of a side's chain.
fn ends(side: Side) -> (Side, Side) {
    match side {
        Side::Left | Side::Right => (Side::Bottom, Side::Top),
        Side::Bottom | Side::Top => (Side::Left, Side::Right),
    }
}

fn build_corner_blocks(mesh: &mut QuadMesh, blocks: &[Option<SideBlock>; 4], columns: &EndColumns) {
    for (vert, horiz) in [
        (Side::Left, Side::Bottom),
        (Side::Left, Side::Top),
        (Side::Right, Side::Bottom),
        (Side::Right, Side::Top),
    ] {
        let (vi, hi) = (side_index(vert), side_index(horiz));
        let (Some(vb), Some(hb)) = (blocks[vi].as_ref(), blocks[hi].as_ref()) else {
            continue;
        };
        // The vertical block's column at its end next to `horiz`, and the
        // horizontal block's column at its end next to `vert`.
        let vcol = &columns[vi][usize::from(horiz == Side::Top)];
        let hcol = &columns[hi][usize::from(vert == Side::Right)];
        let (nv, nh) = (vb.offsets.len(), hb.offsets.len());
        let corner = mesh.points[vcol[0] as usize];
        // g[i][k]: i layers out along `vert`, k along `horiz`.
        let mut g = vec![vec![0u32; nh + 1]; nv + 1];
        for (i, row) in g.iter_mut().enumerate() {
            row[0] = vcol[i];
        }
        g[0].copy_from_slice(hcol);
        for (i, row) in g.iter_mut().enumerate().skip(1) {
            let x = corner.x + outward(vert).x * vb.offsets[i - 1];
            for (k, cell) in row.iter_mut().enumerate().skip(1) {
                let y = corner.y + outward(horiz).y * hb.offsets[k - 1];
                let mut bits = 0;
                if i == nv {
                    bits |= vert.bit();
                }
                if k == nh {
                    bits |= horiz.bit();
                }
                *cell = push_point(mesh, DVec2::new(x, y), bits);
            }
        }
        for i in 0..nv {
            for k in 0..nh {
                push_quad(mesh, [g[i][k], g[i + 1][k], g[i + 1][k + 1], g[i][k + 1]]);
            }
        }
    }
}

fn side_index(s: Side) -> usize {
    match s {
        Side::Left => 0,
        Side::Right => 1,
        Side::Bottom => 2,
        Side::Top => 3,
    }
}
