//! Stage 4 — adaptive refinement with templates, no hanging nodes (paper
//! Fig. 1; the 3-refinement templates of Zhang's LBIE mesher).
//!
//! Wall vertices are marked; a closure step marks all four vertices of any
//! quad with two diagonal marks, so only the patterns 0, 1, 2-adjacent, 3
//! and 4 remain. A vertex left unmarked between marked ones (a narrow gap
//! between two walls' bands) is marked too, so that the gap is refined
//! whole rather than by transition templates back to back. Each edge is
//! split at one third of its length from each marked endpoint, and the
//! points are shared by both quads of the edge, so neighbouring templates
//! always agree:
//! 1 mark → 3 quads, 2 adjacent → 7 quads, 3 → 8 quads, 4 → a 3×3 grid of 9.
//! Repeating the step grades the size h, h/3, h/9, … towards the wall.

mod edges;
#[cfg(test)]
mod serial;
mod templates;

use crate::mesh::{PointTag, QuadMesh};
use crate::topology::PointQuads;
use edges::{edge_uses, key, marked_quads, SplitEdges};
use glam::DVec2;
use rayon::prelude::*;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};
use templates::{Spec, Template, MOST_SPECS};

/// Options of stage 4.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RefineOptions {
    /// Refinement levels at the wall; each divides the wall cell size by 3.
    /// Default 2.
    pub levels: u32,
    /// Wall element size in metres; when set it decides the number of
    /// levels (the fewest that reach it). Default: unset.
    pub wall_cell_size: Option<f64>,
    /// The wall cells are kept at least this large (metres) by using fewer
    /// levels: set from the boundary-layer thickness, so that the layers fit
    /// and hand over to core cells of a similar size. Default: unset.
    pub min_wall_cell: Option<f64>,
    /// Frame sides refined as the walls are (a bit set of `Side` bits): the
    /// ground, when it takes boundary layers too (see
    /// `LayerOptions::frame_walls`), so that its layers hand over to cells
    /// of the walls' size rather than to the starting cells. Default 0.
    pub frame_walls: u8,
}

impl Default for RefineOptions {
    fn default() -> Self {
        RefineOptions {
            levels: 2,
            wall_cell_size: None,
            min_wall_cell: None,
            frame_walls: 0,
        }
    }
}

/// The most levels allowed (each multiplies the wall cell count by about 3).
pub const MAX_LEVELS: u32 = 6;

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct RefineResult {
    pub levels: u32,
    /// Quads refined at each level.
    pub refined_per_level: Vec<usize>,
    /// Vertices the closure step marked at each level.
    pub closure_added: Vec<usize>,
    /// Vertices marked at each level because they stood between marked
    /// ones (see `bridge_marks`): narrow gaps refined whole.
    pub bridged: Vec<usize>,
}

/// Number of levels that `opts` asks for, given the starting cell size in metres.
pub fn levels_for(opts: &RefineOptions, start_cell_m: f64) -> u32 {
    level_plan(opts, start_cell_m).used
}

/// The levels asked for and those made, and why they differ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelPlan {
    /// What `levels` or `wall_cell_size` asks for, uncapped.
    pub asked: u32,
    pub used: u32,
    /// The wall cell the boundary-layer stack needs (`min_wall_cell`), when
    /// it is what held the levels back.
    pub held_by_layers: Option<f64>,
}

impl LevelPlan {
    /// The warning a run gives when fewer levels are made than asked for.
    pub fn warning(&self) -> Option<String> {
        (self.used < self.asked).then(|| match self.held_by_layers {
            Some(m) => format!(
                "{} refinement levels asked for, {} made: the boundary-layer stack needs wall cells of at least {m:.3e} m; a thinner stack (fewer layers, a thinner first layer or a smaller yplus) allows more",
                self.asked, self.used
            ),
            None => format!(
                "{} refinement levels asked for, {} made (the most there may be)",
                self.asked, self.used
            ),
        })
    }
}

/// [`levels_for`] with what was asked.
pub fn level_plan(opts: &RefineOptions, start_cell_m: f64) -> LevelPlan {
    let asked = match opts.wall_cell_size {
        Some(w) if w > 0.0 && w < start_cell_m => ((start_cell_m / w).ln() / 3f64.ln())
            .ceil()
            .min(u32::MAX as f64) as u32,
        Some(_) => 0,
        None => opts.levels,
    };
    let capped = asked.min(MAX_LEVELS);
    match opts.min_wall_cell {
        // The most levels that keep the wall cell at least this large.
        Some(m) if m > 0.0 => {
            let room = if start_cell_m > m {
                ((start_cell_m / m).ln() / 3f64.ln()).floor() as u32
            } else {
                0
            };
            LevelPlan {
                asked,
                used: capped.min(room),
                held_by_layers: (room < capped).then_some(m),
            }
        }
        _ => LevelPlan {
            asked,
            used: capped,
            held_by_layers: None,
        },
    }
}

/// Refines at the wall, and at the frame sides in `frame_walls` (`Side`
/// bits), `levels` times.
pub fn refine(mut mesh: QuadMesh, levels: u32, frame_walls: u8) -> (QuadMesh, RefineResult) {
    let mut res = RefineResult {
        levels,
        ..Default::default()
    };
    for _ in 0..levels {
        let mut marks = band_marks(&mesh, frame_walls);
        let (closed, bridged) = close_and_bridge(&mesh, &mut marks);
        res.closure_added.push(closed);
        res.bridged.push(bridged);
        let refined;
        (mesh, refined) = refine_once(mesh, &marks);
        res.refined_per_level.push(refined);
    }
    (mesh, res)
}

/// Marks every vertex of the quads that touch the wall (as LBIE marks the
/// cells the contour crosses), or a frame side in `frame_walls`: the
/// refined band is then a whole cell thick and the transition templates
/// sit away from the wall. In parallel over the quads; every write stores
/// `true`, so their order does not matter.
fn band_marks(mesh: &QuadMesh, frame_walls: u8) -> Vec<bool> {
    let on_wall = |t: &PointTag| t.wall || t.frame & frame_walls != 0;
    let marks: Vec<AtomicBool> = mesh
        .tags
        .iter()
        .map(|t| AtomicBool::new(on_wall(t)))
        .collect();
    mesh.quads.par_iter().for_each(|c| {
        if c.iter().any(|&v| on_wall(&mesh.tags[v as usize])) {
            for &v in c {
                marks[v as usize].store(true, Ordering::Relaxed);
            }
        }
    });
    marks.into_iter().map(AtomicBool::into_inner).collect()
}

/// Closure and bridging until neither marks another vertex (each can make
/// work for the other); returns how many vertices each marked.
fn close_and_bridge(mesh: &QuadMesh, marks: &mut [bool]) -> (usize, usize) {
    let mut closed = close_marks(mesh, marks);
    let mut bridged = 0;
    loop {
        let more = bridge_marks(mesh, marks);
        if more == 0 {
            return (closed, bridged);
        }
        bridged += more;
        closed += close_marks(mesh, marks);
    }
}

/// Marks every unmarked vertex that stands between marked ones: three or
/// more of its edge neighbours marked, or two that share none of its quads
/// (across it, not round a corner). Such a vertex is a strip one vertex
/// wide between two refined regions (a gap between two walls a few cells
/// across): both its sides would take transition templates back to back,
/// squeezed between the walls' refined bands, and smoothing cannot make
/// those cells good. Returns how many vertices it marked.
fn bridge_marks(mesh: &QuadMesh, marks: &mut [bool]) -> usize {
    // Per unmarked corner of a quad with marks: that corner's marked
    // neighbours along the quad's edges, and `CORNERED` if both are marked.
    // Only the quads at the edge of the marked region give any, so these
    // are few beside the mesh (an array over every point cost more than
    // the pass that marks the bands).
    const CORNERED: u16 = 0x100;
    let mut seen: Vec<(u32, u16)> = {
        let marks = &*marks;
        mesh.quads
            .par_iter()
            .filter(|c| {
                let n = c.iter().filter(|&&w| marks[w as usize]).count();
                n > 0 && n < 4
            })
            .flat_map_iter(|c| {
                let marked = c.map(|w| marks[w as usize]);
                (0..4).filter(move |&k| !marked[k]).filter_map(move |k| {
                    let (next, prev) = (marked[(k + 1) % 4], marked[(k + 3) % 4]);
                    // Each inner edge v → w is the "next" edge of exactly
                    // one of v's quads, and so is an edge on the frame that
                    // leaves v counter-clockwise; the one that reaches v is
                    // the "previous" edge of its only quad (v is on no
                    // wall: wall points are marked). So each marked
                    // neighbour counts once.
                    let (v, w) = (c[k] as usize, c[(k + 3) % 4] as usize);
                    let prev_on_frame = mesh.tags[v].frame & mesh.tags[w].frame != 0;
                    let count = next as u16 + (prev && prev_on_frame) as u16;
                    let code = count | if next && prev { CORNERED } else { 0 };
                    (code != 0).then_some((c[k], code))
                })
            })
            .collect()
    };
    // Sums and ors per point: the same in any order.
    seen.par_sort_unstable_by_key(|&(v, _)| v);
    let mut added = 0;
    for run in seen.chunk_by(|a, b| a.0 == b.0) {
        let v = run[0].0 as usize;
        let count: u16 = run.iter().map(|&(_, code)| code & 0xff).sum();
        let cornered = run.iter().any(|&(_, code)| code & CORNERED != 0);
        if !marks[v] && (count >= 3 || (count == 2 && !cornered)) {
            marks[v] = true;
            added += 1;
        }
    }
    added
}

/// The rotation r and kind of a quad's mark pattern after closure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pattern {
    None,
    One(usize),
    Adjacent(usize),
    /// Marks at r, r+1, r+2.
    Three(usize),
    All,
    /// Two diagonal marks: needs closure.
    Open,
}

fn pattern(c: &[u32; 4], marks: &[bool]) -> Pattern {
    let m = [
        marks[c[0] as usize],
        marks[c[1] as usize],
        marks[c[2] as usize],
        marks[c[3] as usize],
    ];
    match m.iter().filter(|x| **x).count() {
        0 => Pattern::None,
        1 => Pattern::One(m.iter().position(|x| *x).unwrap_or(0)),
        2 => (0..4)
            .find(|&r| m[r] && m[(r + 1) % 4])
            .map_or(Pattern::Open, Pattern::Adjacent),
        3 => Pattern::Three((0..4).find(|&r| !m[(r + 3) % 4]).unwrap_or(0)),
        4 => Pattern::All,
        _ => Pattern::Open,
    }
}

/// Marks all four vertices of quads with 3 or 2-diagonal marks until none is
/// left; returns how many vertices it marked. A worklist of the quads around
/// newly marked vertices replaces whole-mesh passes: a closure front that
/// crawls along a staircase wall would otherwise need one pass per step.
/// The result is the least fixpoint, whatever the order: marks are only added.
fn close_marks(mesh: &QuadMesh, marks: &mut [bool]) -> usize {
    let mut added = 0;
    let open = |q: u32, marks: &[bool]| pattern(&mesh.quads[q as usize], marks) == Pattern::Open;
    let mut work: Vec<u32> = {
        let marks = &*marks;
        (0..mesh.quads.len() as u32)
            .into_par_iter()
            .filter(|&q| open(q, marks))
            .collect()
    };
    if work.is_empty() {
        // The usual case: the map below is then not built at all.
        return 0;
    }
    let around = PointQuads::new(mesh);
    while let Some(q) = work.pop() {
        let c = mesh.quads[q as usize];
        if pattern(&c, marks) != Pattern::Open {
            continue;
        }
        for v in c {
            if !marks[v as usize] {
                marks[v as usize] = true;
                added += 1;
                work.extend(around.of(v).iter().copied().filter(|&n| open(n, marks)));
            }
        }
    }
    added
}

/// Where the point of one of a quad's template specs comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Source {
    /// Added by this quad: an inside point, or an edge point the quad is
    /// the first to need (entry, slot); or an edge point of no entry,
    /// added each time (`Loose`, as the serial order did; cannot happen
    /// for edges of a marked end).
    Inside,
    Own(usize, usize),
    Loose,
    /// Created by a lower quad (entry, slot).
    Shared(usize, usize),
    /// The same edge point as the quad's spec at this index.
    Repeat(usize),
}

impl Source {
    fn adds(self) -> bool {
        matches!(self, Source::Inside | Source::Own(..) | Source::Loose)
    }
}

/// Quads per block of the parallel passes.
const BLOCK: usize = 16_384;

/// One refinement step. Only the marked quads are visited: the others
/// are copied as runs. The new points go after the old ones, in the old
/// points' own buffer (grown in place, so the old points are neither
/// copied nor faulted in again), numbered as the serial order numbered
/// them: quad by quad and, within a quad, in its template's order. The
/// blocks first count what they add, then fill their points, then their
/// quads, each pass in parallel, so the mesh is the same whatever the
/// thread count.
fn refine_once(mesh: QuadMesh, marks: &[bool]) -> (QuadMesh, usize) {
    let QuadMesh {
        mut points,
        mut tags,
        quads: old_quads,
    } = mesh;
    let marked = marked_quads(&old_quads, marks);
    let r = Refiner {
        quads: &old_quads,
        marks,
        edges: SplitEdges::new(points.len(), edge_uses(&old_quads, &marked, marks)),
    };
    let blocks: Vec<Block> = (0..old_quads.len())
        .step_by(BLOCK)
        .map(|s| {
            let quads = s..(s + BLOCK).min(old_quads.len());
            let from = marked.partition_point(|&q| (q as usize) < quads.start);
            let to = marked.partition_point(|&q| (q as usize) < quads.end);
            Block {
                quads,
                marked: &marked[from..to],
            }
        })
        .collect();
    let sizes: Vec<BlockSize> = blocks.par_iter().map(|b| r.size_of(b)).collect();
    let n0 = points.len();
    let added: usize = sizes.iter().map(|s| s.points).sum();
    points.resize(n0 + added, DVec2::ZERO);
    tags.resize(n0 + added, PointTag::INTERIOR);
    let firsts: Vec<u32> = sizes
        .iter()
        .scan(n0, |next, s| {
            let first = *next;
            *next += s.points;
            Some(first as u32)
        })
        .collect();
    {
        let (old_points, new_points) = points.split_at_mut(n0);
        let (old_tags, new_tags) = tags.split_at_mut(n0);
        let old = (&*old_points, &*old_tags);
        let point_runs = runs(new_points, sizes.iter().map(|s| s.points));
        let tag_runs = runs(new_tags, sizes.iter().map(|s| s.points));
        (blocks.par_iter(), point_runs, tag_runs, firsts.par_iter())
            .into_par_iter()
            .for_each(|(b, p, t, &first)| r.add_points(b, old, first, p, t));
    }
    let mut quads = vec![[0u32; 4]; sizes.iter().map(|s| s.quads).sum()];
    let quad_runs = runs(&mut quads, sizes.iter().map(|s| s.quads));
    (blocks.par_iter(), quad_runs, firsts.par_iter())
        .into_par_iter()
        .for_each(|(b, out, &first)| r.add_quads(b, first, out));
    let refined = sizes.iter().map(|s| s.refined).sum();
    (
        QuadMesh {
            points,
            tags,
            quads,
        },
        refined,
    )
}

/// A run of quads and its marked quads.
struct Block<'a> {
    quads: Range<usize>,
    marked: &'a [u32],
}

/// `slice` cut into consecutive runs of the given lengths.
fn runs<T>(mut slice: &mut [T], lens: impl Iterator<Item = usize>) -> Vec<&mut [T]> {
    lens.map(|n| {
        let (run, rest) = std::mem::take(&mut slice).split_at_mut(n);
        slice = rest;
        run
    })
    .collect()
}

/// What one block of quads adds.
#[derive(Debug, Clone, Copy, Default)]
struct BlockSize {
    points: usize,
    quads: usize,
    refined: usize,
}

struct Refiner<'a> {
    /// The quads before this step.
    quads: &'a [[u32; 4]],
    marks: &'a [bool],
    edges: SplitEdges,
}

impl Refiner<'_> {
    /// Quad q's template and its corners rotated to it, or None if the
    /// quad stays whole.
    fn template(&self, q: usize) -> Option<(&'static Template, [u32; 4])> {
        let c = &self.quads[q];
        match pattern(c, self.marks) {
            Pattern::None | Pattern::Open => None,
            Pattern::One(rot) => Some((&templates::ONE, rotate(c, rot))),
            Pattern::Adjacent(rot) => Some((&templates::ADJACENT, rotate(c, rot))),
            Pattern::Three(rot) => Some((&templates::THREE, rotate(c, rot))),
            Pattern::All => Some((&templates::ALL, *c)),
        }
    }

    /// Where each of the template's points comes from, for quad q with
    /// rotated corners c.
    fn sources(&self, q: usize, t: &Template, c: &[u32; 4]) -> [Source; MOST_SPECS] {
        let mut out = [Source::Inside; MOST_SPECS];
        for (i, spec) in t.specs.iter().enumerate() {
            out[i] = match *spec {
                Spec::Inside(..) => Source::Inside,
                Spec::Edge(from, to) => {
                    let (a, b) = (c[from as usize], c[to as usize]);
                    let k = key(a, b);
                    let slot = usize::from(a != k.0);
                    match self.edges.find(k) {
                        None => Source::Loose,
                        Some(e) if self.edges.owner[e] != q as u32 => Source::Shared(e, slot),
                        Some(e) => out[..i]
                            .iter()
                            .position(|s| *s == Source::Own(e, slot))
                            .map_or(Source::Own(e, slot), Source::Repeat),
                    }
                }
            };
        }
        out
    }

    fn size_of(&self, block: &Block) -> BlockSize {
        let mut size = BlockSize {
            quads: block.quads.len(),
            ..Default::default()
        };
        for &q in block.marked {
            let Some((t, c)) = self.template(q as usize) else {
                continue;
            };
            let sources = self.sources(q as usize, t, &c);
            size.points += sources[..t.specs.len()].iter().filter(|s| s.adds()).count();
            size.quads += t.quads.len() - 1;
            size.refined += 1;
        }
        size
    }

    /// Writes the block's added points, numbered from `first`, and records
    /// each edge point in its entry; `old` holds the points before the step.
    fn add_points(
        &self,
        block: &Block,
        old: (&[DVec2], &[PointTag]),
        first: u32,
        points: &mut [DVec2],
        tags: &mut [PointTag],
    ) {
        let (at, tag_of) = old;
        let mut k = 0;
        for &q in block.marked {
            let Some((t, c)) = self.template(q as usize) else {
                continue;
            };
            let sources = self.sources(q as usize, t, &c);
            for (spec, source) in t.specs.iter().zip(sources) {
                let (p, tag) = match (*spec, source) {
                    (_, Source::Shared(..) | Source::Repeat(_)) => continue,
                    (Spec::Inside(u, v), _) => (bilinear(at, &c, u, v), PointTag::INTERIOR),
                    (Spec::Edge(from, to), _) => {
                        let (a, b) = (c[from as usize] as usize, c[to as usize] as usize);
                        let tag = match source {
                            Source::Own(e, _) if self.edges.uses[e] == 1 => {
                                boundary_tag(tag_of[a], tag_of[b])
                            }
                            _ => PointTag::INTERIOR,
                        };
                        ((2.0 * at[a] + at[b]) / 3.0, tag)
                    }
                };
                if let Source::Own(e, slot) = source {
                    self.edges.near[e][slot].store(first + k as u32, Ordering::Relaxed);
                }
                points[k] = p;
                tags[k] = tag;
                k += 1;
            }
        }
    }

    /// Writes the block's quads: the unmarked ones as they were, each
    /// marked one as its template's; its added points are numbered from
    /// `first`.
    fn add_quads(&self, block: &Block, first: u32, out: &mut [[u32; 4]]) {
        let (mut next, mut n, mut copied) = (first, 0, block.quads.start);
        for &q in block.marked {
            let q = q as usize;
            let Some((t, c)) = self.template(q) else {
                continue;
            };
            append(out, &mut n, &self.quads[copied..q]);
            copied = q + 1;
            let sources = self.sources(q, t, &c);
            let mut local = [0u32; 4 + MOST_SPECS];
            local[..4].copy_from_slice(&c);
            for (i, source) in sources[..t.specs.len()].iter().enumerate() {
                local[4 + i] = match *source {
                    Source::Shared(e, slot) => self.edges.near[e][slot].load(Ordering::Relaxed),
                    Source::Repeat(j) => local[4 + j],
                    _ => {
                        next += 1;
                        next - 1
                    }
                };
            }
            for quad in t.quads {
                out[n] = quad.map(|l| local[l as usize]);
                n += 1;
            }
        }
        append(out, &mut n, &self.quads[copied..block.quads.end]);
    }
}

/// Copies `run` into `out` at `*n` and moves `*n` past it.
fn append(out: &mut [[u32; 4]], n: &mut usize, run: &[[u32; 4]]) {
    out[*n..*n + run.len()].copy_from_slice(run);
    *n += run.len();
}

/// The point at bilinear coordinates (u, v) over corners c.
fn bilinear(at: &[DVec2], c: &[u32; 4], u: f64, v: f64) -> DVec2 {
    let p = |k: usize| at[c[k] as usize];
    (1.0 - u) * (1.0 - v) * p(0) + u * (1.0 - v) * p(1) + u * v * p(2) + (1.0 - u) * v * p(3)
}

fn rotate(c: &[u32; 4], r: usize) -> [u32; 4] {
    [c[r], c[(r + 1) % 4], c[(r + 2) % 4], c[(r + 3) % 4]]
}

/// Tag of a point inserted on a boundary edge between points tagged a and b.
fn boundary_tag(a: PointTag, b: PointTag) -> PointTag {
    let frame = a.frame & b.frame;
    if frame != 0 {
        PointTag { frame, wall: false }
    } else {
        PointTag {
            frame: 0,
            wall: true,
        }
    }
}

#[cfg(test)]
mod tests;
