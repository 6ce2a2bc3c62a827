//! The quads around one point, copied out once per look of the smoother.
//!
//! A look reads the same few quads several times: for the target, for the
//! convergence test and for each trial step. Going through the index arrays
//! each time cost a tenth of the smoothing stage in gathers alone; a star
//! gathers once. The measures are the smoother's own (`move_quality`,
//! `edge_lengths`), applied to the copies in quad order, so the bits are
//! those of reading the mesh.

use crate::mesh::{corner_mask, with_corner, QuadMesh};
use crate::smooth::{edge_lengths, move_quality, surely_below, surely_reaches};
use crate::topology::PointQuads;
use glam::DVec2;
use smallvec::SmallVec;

/// Quads a star holds without allocating (interior points have four; the
/// templates and the layer corners give up to seven or eight).
const INLINE_QUADS: usize = 8;

pub(crate) struct Star {
    /// The corners of each quad around the point, counter-clockwise.
    quads: SmallVec<[[DVec2; 4]; INLINE_QUADS]>,
    /// Which corner of each quad is the point.
    slots: SmallVec<[u8; INLINE_QUADS]>,
    /// Where the point stands.
    at: DVec2,
}

/// Which corner of `ids` is v (the first if several, 0 if none), from
/// [`corner_mask`] (no branch per corner).
#[inline]
fn slot_of(ids: [u32; 4], v: u32) -> u8 {
    // With no match the sentinel bit gives 4, and & 3 gives 0.
    ((corner_mask(ids, v) | 16).trailing_zeros() & 3) as u8
}

impl Star {
    pub(crate) fn gather(mesh: &QuadMesh, around: &PointQuads, v: u32) -> Star {
        let mut star = Star::empty();
        star.refill(mesh, around, v);
        star
    }

    /// A star of no quads, to be refilled.
    pub(crate) fn empty() -> Star {
        Star {
            quads: SmallVec::new(),
            slots: SmallVec::new(),
            at: DVec2::ZERO,
        }
    }

    /// [`Star::gather`] into this star, its quads found through the maps.
    #[inline]
    pub(crate) fn refill(&mut self, mesh: &QuadMesh, around: &PointQuads, v: u32) {
        self.fill(&mesh.points, around.corner_ids(&mesh.quads, v), v);
    }

    /// [`Star::refill`] from the corner ids of v's quads, in the point →
    /// quads map's order (a sweep's [`crate::star_table::StarTable`]). A
    /// sweep keeps one star per piece of work and refills it, because a
    /// star returned by value is a 560-byte copy per look.
    #[inline]
    pub(crate) fn refill_from(&mut self, points: &[DVec2], quads: &[[u32; 4]], v: u32) {
        self.fill(points, quads.iter().copied(), v);
    }

    /// The star of v over the quads of corner ids `quads`, in their order.
    #[inline]
    fn fill(&mut self, points: &[DVec2], quads: impl Iterator<Item = [u32; 4]>, v: u32) {
        self.quads.clear();
        self.slots.clear();
        self.at = points[v as usize];
        for ids in quads {
            self.quads.push(ids.map(|w| points[w as usize]));
            self.slots.push(slot_of(ids, v));
        }
    }

    /// Where the point stands.
    pub(crate) fn at(&self) -> DVec2 {
        self.at
    }

    /// Mean length of the quads' edges (shared edges counted once per quad).
    pub(crate) fn mean_edge_length(&self) -> f64 {
        let (sum, count) = self.quads.iter().fold((0.0, 0usize), |(s, n), c| {
            (s + edge_lengths(c).into_iter().sum::<f64>(), n + 4)
        });
        sum / count.max(1) as f64
    }

    /// The move quality of each quad if the point stood at `at`, in quad
    /// order (lazily, so the early-stopping tests measure only what they need).
    fn qualities_at(&self, at: DVec2) -> impl Iterator<Item = f64> + '_ {
        self.corners_at(at).map(move_quality)
    }

    /// Worst move quality of the quads if the point stood at `at`.
    pub(crate) fn quality_at(&self, at: DVec2) -> f64 {
        self.qualities_at(at).fold(f64::INFINITY, f64::min)
    }

    /// The corners of each quad with the point at `at` (see [`with_corner`]).
    fn corners_at(&self, at: DVec2) -> impl Iterator<Item = [DVec2; 4]> + '_ {
        self.quads
            .iter()
            .zip(&self.slots)
            .map(move |(c, &k)| with_corner(c, k as usize, at))
    }

    /// [`Star::quality_at`] where that is below `floor`; where it is not,
    /// some value at or above `floor` (infinity if every quad surely clears
    /// it). Only the quads that [`surely_reaches`] cannot clear are measured:
    /// the answer decides `>= floor` as `quality_at` does, and below the
    /// floor it is the same minimum, to the bit (the cleared quads, at or
    /// above the floor, cannot be the minimum).
    pub(crate) fn quality_at_or_above(&self, at: DVec2, floor: f64) -> f64 {
        self.corners_at(at)
            .filter(|c| !surely_reaches(c, floor))
            .map(move_quality)
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether [`Star::quality_at`] would be above 0 and at or above
    /// `floor`, stopping at the first quad that is not. A NaN quality is
    /// passed over, as the minimum in `quality_at` passes over it. Quads
    /// that surely clear a positive floor are not measured.
    pub(crate) fn all_quads_reach(&self, at: DVec2, floor: f64) -> bool {
        self.corners_at(at).all(|c| {
            surely_reaches(&c, floor) || {
                let q = move_quality(c);
                q.is_nan() || (q > 0.0 && q >= floor)
            }
        })
    }

    /// [`Star::quality_at`] if it is above `floor`, else None (NaN passed
    /// over, as there). The hill climb tries eight positions around one
    /// point, and most are refused by a quad that [`surely_below`] refuses
    /// without a square root: every quad is put to that test before any is
    /// measured (on a 4 m skyline, 163,000 of the core's 618,000 trials
    /// were refused by a later quad after one or two full measures, and a
    /// sure test caught all but 85 of them). The refusing quad moves to the
    /// front, where the next trial meets it first. A minimum does not
    /// depend on the order of its terms, so neither does the answer.
    pub(crate) fn quality_above(&mut self, at: DVec2, floor: f64) -> Option<f64> {
        let sure = self.corners_at(at).position(|c| surely_below(&c, floor));
        if let Some(i) = sure {
            self.move_to_front(i);
            return None;
        }
        let mut worst = f64::INFINITY;
        let refused = self
            .qualities_at(at)
            .enumerate()
            .filter(|(_, q)| !q.is_nan())
            .find_map(|(i, q)| {
                let above = q > floor;
                worst = worst.min(q);
                (!above).then_some(i)
            });
        match refused {
            Some(i) => {
                self.move_to_front(i);
                None
            }
            None => Some(worst),
        }
    }

    /// Puts quad i first (the others keep their places but the first's).
    fn move_to_front(&mut self, i: usize) {
        self.quads.swap(0, i);
        self.slots.swap(0, i);
    }

    /// The smallest corner sine of the quads at their corners opposite the
    /// point, which no move of the point changes: a quad's move quality is
    /// at most its worst corner sine, so no position of the point lifts
    /// the star's quality above this. Computed as [`move_quality`] computes
    /// those corners, to the bit.
    pub(crate) fn opposite_corners_floor(&self) -> f64 {
        self.quads
            .iter()
            .zip(&self.slots)
            .map(|(c, &k)| {
                let o = (k as usize + 2) % 4;
                let (before, at, after) = (c[(o + 3) % 4], c[o], c[(o + 1) % 4]);
                let d = before.distance(at) * at.distance(after);
                if d > 0.0 {
                    (at - before).perp_dot(after - at) / d
                } else {
                    -1.0
                }
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Worst move quality where the point stands.
    pub(crate) fn quality(&self) -> f64 {
        self.quality_at(self.at)
    }

    /// The centroid of the quads' centroids weighted by their areas; where
    /// the point stands if they have none.
    pub(crate) fn area_weighted_centroid(&self) -> DVec2 {
        let (mut sum, mut weight) = (DVec2::ZERO, 0.0);
        for p in &self.quads {
            let area = 0.5 * (p[2] - p[0]).perp_dot(p[3] - p[1]);
            let centroid = 0.25 * (p[0] + p[1] + p[2] + p[3]);
            sum += centroid * area.abs();
            weight += area.abs();
        }
        if weight > 0.0 {
            sum / weight
        } else {
            self.at
        }
    }

    /// Squared distance from the point to the nearest other corner.
    pub(crate) fn nearest_squared(&self) -> f64 {
        self.quads
            .iter()
            .zip(&self.slots)
            .flat_map(|(c, &k)| {
                c.iter()
                    .enumerate()
                    .filter(move |(i, _)| *i != k as usize)
                    .map(|(_, p)| p.distance_squared(self.at))
            })
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Four quads around the origin point, their outer corners shifted by
    /// `jitter` (so some are poor, some folded).
    fn star(jitter: &[(f64, f64)]) -> Star {
        let ring: Vec<DVec2> = (0..8)
            .map(|k| {
                let a = k as f64 * std::f64::consts::FRAC_PI_4;
                let r = if k % 2 == 0 {
                    1.0
                } else {
                    std::f64::consts::SQRT_2
                };
                DVec2::new(a.cos(), a.sin()) * r + DVec2::new(jitter[k].0, jitter[k].1)
            })
            .collect();
        let centre = DVec2::ZERO;
        let quads: SmallVec<[[DVec2; 4]; INLINE_QUADS]> = (0..4)
            .map(|q| [centre, ring[2 * q], ring[2 * q + 1], ring[(2 * q + 2) % 8]])
            .collect();
        Star {
            quads,
            slots: SmallVec::from_slice(&[0, 0, 0, 0]),
            at: centre,
        }
    }

    #[test]
    fn slot_of_finds_the_first_matching_corner() {
        assert_eq!(slot_of([5, 6, 7, 8], 7), 2);
        assert_eq!(slot_of([5, 6, 7, 8], 5), 0);
        assert_eq!(slot_of([5, 6, 7, 8], 8), 3);
        assert_eq!(slot_of([5, 6, 7, 8], 9), 0, "none: 0, as before");
        assert_eq!(slot_of([1, 4, 4, 2], 4), 1, "several: the first");
    }

    #[test]
    fn a_refilled_star_is_the_gathered_one() {
        // A 3 × 3 grid of unit quads: the middle points have four quads,
        // the corners one, so a refill after a larger star must shrink.
        let mut mesh = QuadMesh::default();
        for j in 0..4 {
            for i in 0..4 {
                mesh.points
                    .push(DVec2::new(i as f64, j as f64 + 0.1 * i as f64));
                mesh.tags.push(crate::mesh::PointTag::INTERIOR);
            }
        }
        for j in 0..3u32 {
            for i in 0..3u32 {
                let v = j * 4 + i;
                mesh.quads.push([v, v + 1, v + 5, v + 4]);
            }
        }
        let around = PointQuads::new(&mesh);
        let mut kept = Star::empty();
        let mut from_ids = Star::empty();
        for v in [5, 0, 6, 15, 9] {
            kept.refill(&mesh, &around, v);
            let ids: Vec<[u32; 4]> = around.corner_ids(&mesh.quads, v).collect();
            from_ids.refill_from(&mesh.points, &ids, v);
            let fresh = Star::gather(&mesh, &around, v);
            for star in [&kept, &from_ids] {
                assert_eq!(star.quads.as_slice(), fresh.quads.as_slice(), "point {v}");
                assert_eq!(star.slots.as_slice(), fresh.slots.as_slice(), "point {v}");
                assert_eq!(star.at(), fresh.at());
            }
        }
    }

    proptest! {
        /// The early-stopping tests decide exactly as the full minimum does.
        #[test]
        fn early_stops_agree_with_the_full_minimum(
            jitter in proptest::collection::vec((-0.9f64..0.9, -0.9f64..0.9), 8),
            at in (-0.8f64..0.8, -0.8f64..0.8),
            floor in -0.5f64..1.0,
        ) {
            let s = star(&jitter);
            let at = DVec2::new(at.0, at.1);
            let q = s.quality_at(at);
            prop_assert_eq!(s.all_quads_reach(at, floor), q > 0.0 && q >= floor);
            let mut s = s;
            let above = s.quality_above(at, floor).map(f64::to_bits);
            prop_assert_eq!(above, (q > floor).then_some(q.to_bits()));
        }

        /// Measuring only the quads the sure bound cannot clear decides
        /// `>= floor` as the full minimum does, and below the floor gives
        /// the full minimum to the bit.
        #[test]
        fn the_sure_bound_keeps_the_minimum_below_the_floor(
            jitter in proptest::collection::vec((-0.9f64..0.9, -0.9f64..0.9), 8),
            at in (-0.8f64..0.8, -0.8f64..0.8),
            floor in -0.5f64..1.0,
        ) {
            let s = star(&jitter);
            let at = DVec2::new(at.0, at.1);
            let (q, r) = (s.quality_at(at), s.quality_at_or_above(at, floor));
            prop_assert_eq!(r >= floor, q >= floor);
            if q < floor {
                prop_assert_eq!(r.to_bits(), q.to_bits());
            }
        }

        /// Reordered by refusals, the star still answers as the full minimum.
        #[test]
        fn refusals_reorder_without_changing_answers(
            jitter in proptest::collection::vec((-0.9f64..0.9, -0.9f64..0.9), 8),
            trials in proptest::collection::vec(((-0.8f64..0.8, -0.8f64..0.8), -0.5f64..1.0), 1..12),
        ) {
            let fresh = star(&jitter);
            let mut s = star(&jitter);
            for ((x, y), floor) in trials {
                let at = DVec2::new(x, y);
                let q = fresh.quality_at(at);
                prop_assert_eq!(s.quality_above(at, floor), (q > floor).then_some(q));
            }
        }
    }
}
