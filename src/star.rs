//! The quads around one point, copied out once per look of the smoother.
//!
//! A look reads the same few quads several times: for the target, for the
//! convergence test and for each trial step. Going through the index arrays
//! each time cost a tenth of the smoothing stage in gathers alone; a star
//! gathers once. Every function here computes exactly what the per-mesh
//! version in `smooth` does, in the same order, so the bits do not change.

use crate::mesh::QuadMesh;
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

impl Star {
    pub(crate) fn gather(mesh: &QuadMesh, around: &PointQuads, v: u32) -> Star {
        let mut quads = SmallVec::new();
        let mut slots = SmallVec::new();
        for &q in around.of(v) {
            let ids = mesh.quads[q as usize];
            quads.push(mesh.corners(q as usize));
            slots.push(ids.iter().position(|&w| w == v).unwrap_or(0) as u8);
        }
        Star {
            quads,
            slots,
            at: mesh.points[v as usize],
        }
    }

    /// Where the point stands.
    pub(crate) fn at(&self) -> DVec2 {
        self.at
    }

    /// Mean length of the quads' edges (shared edges counted once per quad).
    pub(crate) fn mean_edge_length(&self) -> f64 {
        let (sum, count) = self.quads.iter().fold((0.0, 0usize), |(s, n), c| {
            (
                s + (0..4).map(|k| c[k].distance(c[(k + 1) % 4])).sum::<f64>(),
                n + 4,
            )
        });
        sum / count.max(1) as f64
    }

    /// Worst move quality of the quads if the point stood at `at`.
    pub(crate) fn quality_at(&self, at: DVec2) -> f64 {
        self.quads
            .iter()
            .zip(&self.slots)
            .map(|(c, &k)| {
                let mut c = *c;
                c[k as usize] = at;
                crate::smooth::move_quality(c)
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
