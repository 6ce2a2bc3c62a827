//! Making room for a boundary-layer stack: after pillowing, the core points
//! near the walls move outwards with the stack, by an amount that falls
//! linearly from the full stack height at the wall to nothing at `reach`
//! stack heights away (snappyHexMesh shrinks its mesh the same way before
//! adding layers).
//!
//! Without this, the stack's outer points land on top of the small template
//! cells that refinement leaves next to the wall, and smoothing — which
//! never accepts an inverted quad — cannot pull them back out; the layer
//! then had to be compressed there, most of all at convex corners, where it
//! pinched to a wedge. A displacement that falls off linearly over `reach`
//! heights compresses the band by at most 1 − 1/`reach` and cannot invert a
//! cell whose points keep their order along the wall normal.

use crate::mesh::QuadMesh;
use glam::DVec2;
use rayon::prelude::*;

/// A core point this many stack heights from the nearest wall point no
/// longer moves.
pub const REACH: f64 = 3.0;

/// A wall edge with the stack vectors of its two ends (from the wall point
/// to its outermost layer point).
#[derive(Debug, Clone, Copy)]
pub struct WallSegment {
    pub a: DVec2,
    pub b: DVec2,
    pub stack_a: DVec2,
    pub stack_b: DVec2,
}

impl WallSegment {
    /// Distance² from p to the segment, and the stack vector interpolated
    /// at the nearest point (so a straight wall moves its band uniformly).
    fn nearest(&self, p: DVec2) -> (f64, DVec2) {
        let ab = self.b - self.a;
        let t = if ab.length_squared() > 0.0 {
            ((p - self.a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = self.a + ab * t;
        (q.distance_squared(p), self.stack_a.lerp(self.stack_b, t))
    }
}

/// Moves `points[v]` for every `movable[v]` by the stack of the nearest
/// wall segment, falling off linearly. A point on one frame side slides
/// along it only: `slide[v]` is the unit direction it may move along, or
/// None for a free point. With `only`, the listed points alone.
pub fn make_room(
    mesh: &mut QuadMesh,
    movable: impl Fn(usize) -> bool + Sync,
    slide: impl Fn(usize) -> Option<DVec2> + Sync,
    (walls, only): (&[WallSegment], Option<&[u32]>),
) -> usize {
    let Some(grid) = wall_grid(walls) else {
        return 0;
    };
    // Each point's move reads only the walls, so all points move at once.
    let Some(points) = only else {
        return mesh
            .points
            .par_iter_mut()
            .enumerate()
            .map(|(v, p)| match movable(v) {
                true => grid.move_point(p, slide(v), walls),
                false => 0,
            })
            .sum();
    };
    // The listed points alone (each once): the same moves, without a pass
    // over every point of a mesh that moves a few of them.
    let moved: Vec<(usize, DVec2)> = points
        .par_iter()
        .map(|&v| v as usize)
        .filter(|&v| movable(v))
        .filter_map(|v| {
            let mut p = mesh.points[v];
            (grid.move_point(&mut p, slide(v), walls) == 1).then_some((v, p))
        })
        .collect();
    for &(v, p) in &moved {
        mesh.points[v] = p;
    }
    moved.len()
}

/// The walls binned for [`make_room`], or None when no stack has height.
fn wall_grid(walls: &[WallSegment]) -> Option<Buckets> {
    let longest = walls
        .iter()
        .map(|w| w.stack_a.length().max(w.stack_b.length()))
        .fold(0.0, f64::max);
    let edge = walls.iter().map(|w| w.a.distance(w.b)).fold(0.0, f64::max);
    // A bin as large as the reach plus half an edge: every segment that can
    // move a point has its midpoint in the point's 3×3 bins.
    (longest > 0.0).then(|| Buckets::new(walls, REACH * longest + edge))
}

/// Wall segments binned by midpoint on a square grid of `size`, so a point
/// finds the walls within reach in its 3×3 neighbourhood of bins. The grid
/// is stored in blocks of `BLOCK`×`BLOCK` bins, and only the blocks that
/// hold a segment get their bins: bins as small as the reach cover a
/// large domain in tens of millions of mostly empty bins (a 3.5M-quad
/// skyline: 30M bins, 240 MB and 0.13 s to build, for 120k segments).
struct Buckets {
    size: f64,
    origin: DVec2,
    nx: usize,
    ny: usize,
    /// Blocks across.
    bx: usize,
    /// Per block, its rank among the occupied blocks, or `u32::MAX`.
    block: Vec<u32>,
    /// Per occupied block, `BLOCK²` + 1 offsets into `items` (CSR over the
    /// block's bins in row-major order).
    start: Vec<u32>,
    items: Vec<u32>,
}

/// Bins per block side.
const BLOCK: usize = 16;

fn midpoint(w: &WallSegment) -> DVec2 {
    0.5 * (w.a + w.b)
}

impl Buckets {
    /// Moves p by its displacement (along `slide` when it has one): 1 if
    /// it moved, else 0.
    fn move_point(&self, p: &mut DVec2, slide: Option<DVec2>, walls: &[WallSegment]) -> usize {
        let Some(d) = self.displacement(*p, walls) else {
            return 0;
        };
        let d = match slide {
            Some(t) => t * d.dot(t),
            None => d,
        };
        if d == DVec2::ZERO {
            return 0;
        }
        *p += d;
        1
    }

    fn new(walls: &[WallSegment], size: f64) -> Self {
        let mut lo = DVec2::splat(f64::MAX);
        let mut hi = DVec2::splat(f64::MIN);
        for w in walls {
            lo = lo.min(midpoint(w));
            hi = hi.max(midpoint(w));
        }
        let nx = (((hi.x - lo.x) / size).floor() as usize).min(1 << 15) + 1;
        let ny = (((hi.y - lo.y) / size).floor() as usize).min(1 << 15) + 1;
        let (bx, by) = (nx.div_ceil(BLOCK), ny.div_ceil(BLOCK));
        let mut b = Buckets {
            size,
            origin: lo,
            nx,
            ny,
            bx,
            block: vec![u32::MAX; bx * by],
            start: Vec::new(),
            items: vec![0; walls.len()],
        };
        let cells: Vec<(usize, usize)> = walls.iter().map(|w| b.clamped(midpoint(w))).collect();
        let mut occupied = 0u32;
        for &(i, j) in &cells {
            let k = b.block_of(i, j);
            if b.block[k] == u32::MAX {
                b.block[k] = occupied;
                occupied += 1;
            }
        }
        let per = BLOCK * BLOCK + 1;
        b.start = vec![0; occupied as usize * per];
        let slots: Vec<usize> = cells
            .iter()
            .map(|&(i, j)| {
                b.block[b.block_of(i, j)] as usize * per + (j % BLOCK) * BLOCK + i % BLOCK
            })
            .collect();
        for &s in &slots {
            b.start[s + 1] += 1;
        }
        // One running sum over all blocks: each block's offsets continue
        // the last one's, so a bin's range is start[s]..start[s + 1].
        let mut sum = 0;
        for block in b.start.chunks_mut(per) {
            block[0] = sum;
            for offset in &mut block[1..] {
                sum += *offset;
                *offset = sum;
            }
        }
        // Segments in index order, so each bin lists them ascending.
        let mut next = b.start.clone();
        for (w, &s) in slots.iter().enumerate() {
            b.items[next[s] as usize] = w as u32;
            next[s] += 1;
        }
        b
    }

    fn cell(&self, p: DVec2) -> (i64, i64) {
        let q = (p - self.origin) / self.size;
        (q.x.floor() as i64, q.y.floor() as i64)
    }

    /// The bin of p, clamped onto the grid.
    fn clamped(&self, p: DVec2) -> (usize, usize) {
        let (i, j) = self.cell(p);
        (
            i.clamp(0, self.nx as i64 - 1) as usize,
            j.clamp(0, self.ny as i64 - 1) as usize,
        )
    }

    fn block_of(&self, i: usize, j: usize) -> usize {
        (j / BLOCK) * self.bx + i / BLOCK
    }

    /// The segments whose midpoints lie in bin (i, j), ascending.
    fn bin(&self, i: usize, j: usize) -> &[u32] {
        let rank = self.block[self.block_of(i, j)];
        if rank == u32::MAX {
            return &[];
        }
        let s = rank as usize * (BLOCK * BLOCK + 1) + (j % BLOCK) * BLOCK + i % BLOCK;
        &self.items[self.start[s] as usize..self.start[s + 1] as usize]
    }

    /// The nearest wall segment's stack vector, scaled by the linear
    /// fall-off over `REACH` of its height; None beyond reach.
    fn displacement(&self, p: DVec2, walls: &[WallSegment]) -> Option<DVec2> {
        let (ci, cj) = self.cell(p);
        let mut best: Option<(f64, u32, DVec2)> = None;
        for j in cj - 1..=cj + 1 {
            for i in ci - 1..=ci + 1 {
                if i < 0 || j < 0 || i >= self.nx as i64 || j >= self.ny as i64 {
                    continue;
                }
                for &w in self.bin(i as usize, j as usize) {
                    let (d, s) = walls[w as usize].nearest(p);
                    // Ties go to the lower index, so the result does not
                    // depend on the bin order.
                    if best.is_none_or(|(bd, bw, _)| d < bd || (d == bd && w < bw)) {
                        best = Some((d, w, s));
                    }
                }
            }
        }
        let (d2, _, s) = best?;
        let fall = 1.0 - d2.sqrt() / (REACH * s.length());
        (fall > 0.0).then(|| s * fall)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::PointTag;
    use proptest::prelude::*;

    /// The nearest of all segments, ties to the lower index, with the
    /// fall-off of `Buckets::displacement`: what the bins must find.
    fn brute_force(p: DVec2, walls: &[WallSegment]) -> Option<DVec2> {
        let (d2, s) = walls.iter().map(|w| w.nearest(p)).fold(
            None,
            |best: Option<(f64, DVec2)>, (d, s)| match best {
                Some((bd, _)) if bd <= d => best,
                _ => Some((d, s)),
            },
        )?;
        let fall = 1.0 - d2.sqrt() / (REACH * s.length());
        (fall > 0.0).then(|| s * fall)
    }

    proptest! {
        /// Walls scattered over a domain wide enough for many blocks of
        /// bins: the binned search finds what a search of every wall finds.
        #[test]
        fn bins_find_the_nearest_wall_within_reach(
            segs in proptest::collection::vec(
                ((0.0f64..200.0, 0.0f64..40.0), (-0.5f64..0.5, -0.5f64..0.5), 0.01f64..0.2),
                1..80),
            // Points near a wall (an index into segs, wrapped) or anywhere.
            near in proptest::collection::vec((0usize..80, -1.5f64..1.5, -1.5f64..1.5), 1..100),
            anywhere in proptest::collection::vec((-5.0f64..205.0, -5.0f64..45.0), 1..50),
        ) {
            let walls: Vec<WallSegment> = segs
                .iter()
                .map(|&((x, y), (dx, dy), h)| WallSegment {
                    a: DVec2::new(x, y),
                    b: DVec2::new(x + dx, y + dy),
                    stack_a: DVec2::new(0.0, h),
                    stack_b: DVec2::new(h, 0.0),
                })
                .collect();
            let longest = walls
                .iter()
                .map(|w| w.stack_a.length().max(w.stack_b.length()))
                .fold(0.0, f64::max);
            let edge = walls.iter().map(|w| w.a.distance(w.b)).fold(0.0, f64::max);
            let grid = Buckets::new(&walls, REACH * longest + edge);
            let near = near.iter().map(|&(k, dx, dy)| {
                let w = &walls[k % walls.len()];
                0.5 * (w.a + w.b) + DVec2::new(dx, dy)
            });
            let anywhere = anywhere.iter().map(|&(x, y)| DVec2::new(x, y));
            // A wall's midpoint moves by its own stack at least.
            let on_wall = std::iter::once(0.5 * (walls[0].a + walls[0].b));
            let mut moved = 0;
            for p in near.chain(anywhere).chain(on_wall) {
                let found = grid.displacement(p, &walls);
                prop_assert_eq!(found, brute_force(p, &walls));
                moved += found.is_some() as usize;
            }
            prop_assert!(moved > 0);
        }
    }

    #[test]
    fn points_move_with_the_nearest_stack_and_fall_off_linearly() {
        // A wall along the x axis with a stack of 0.1 along +y; points
        // at 0 and 0.15 above it move by 0.1 and 0.05; one at 0.35, beyond
        // REACH · 0.1 = 0.3, stays.
        let mut mesh = QuadMesh {
            points: vec![
                DVec2::new(0.0, 0.0),
                DVec2::new(0.0, 0.15),
                DVec2::new(0.0, 0.35),
            ],
            tags: vec![PointTag::INTERIOR; 3],
            quads: Vec::new(),
        };
        let walls = [WallSegment {
            a: DVec2::new(-1.0, 0.0),
            b: DVec2::new(1.0, 0.0),
            stack_a: DVec2::new(0.0, 0.1),
            stack_b: DVec2::new(0.0, 0.1),
        }];
        let before = mesh.clone();
        let moved = make_room(&mut mesh, |_| true, |_| None, (&walls, None));
        assert_eq!(moved, 2);
        approx::assert_relative_eq!(mesh.points[0].y, 0.1, epsilon = 1e-12);
        approx::assert_relative_eq!(mesh.points[1].y, 0.2, epsilon = 1e-12);
        assert_eq!(mesh.points[2].y, 0.35);
        // Listed points alone: the same moves there, none elsewhere.
        let mut listed = before.clone();
        let moved = make_room(&mut listed, |_| true, |_| None, (&walls, Some(&[1, 2])));
        assert_eq!(moved, 1);
        assert_eq!(listed.points[0], before.points[0]);
        assert_eq!(listed.points[1..], mesh.points[1..]);
    }

    #[test]
    fn a_frame_point_only_slides_along_its_side() {
        let mut mesh = QuadMesh {
            points: vec![DVec2::new(0.0, 0.05)],
            tags: vec![PointTag::INTERIOR],
            quads: Vec::new(),
        };
        let walls = [WallSegment {
            a: DVec2::new(0.0, 0.0),
            b: DVec2::new(1.0, 0.0),
            stack_a: DVec2::new(0.1, 0.1),
            stack_b: DVec2::new(0.1, 0.1),
        }];
        make_room(&mut mesh, |_| true, |_| Some(DVec2::Y), (&walls, None));
        assert_eq!(mesh.points[0].x, 0.0);
        assert!(mesh.points[0].y > 0.05);
    }
}
