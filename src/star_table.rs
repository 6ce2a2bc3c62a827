//! The corner ids of the quads around every point a smoothing sweep looks
//! at, laid out in the order of the looks.
//!
//! A look used to find its quads through the point → quads map (two
//! offsets and a list) and then each quad's corner ids: three scattered
//! reads before the first corner. The sweeps look at the same points in the
//! same order six to ten times, so the ids are copied out once, class after
//! class, and each look reads its own run of them, next to the previous
//! look's. The points' coordinates still come from the mesh, as they move.

use crate::mesh::QuadMesh;
use crate::topology::PointQuads;
use rayon::prelude::*;

/// Looks per piece: the table is built a piece per task, each piece its
/// own allocation (no zeroed whole to fill, no serial sum over all looks).
const PIECE_LOOKS: usize = 4096;

pub(crate) struct StarTable {
    /// Every class's pieces, class after class.
    pieces: Vec<Piece>,
    /// Where each class's pieces start in `pieces`; one more than classes.
    class_pieces: Vec<usize>,
}

/// The quads of up to [`PIECE_LOOKS`] consecutive looks of one class.
struct Piece {
    /// Where each look's quads start in `corners`; one more than looks.
    starts: Vec<u32>,
    /// The corner ids of each look's quads, in the point → quads map's order.
    corners: Vec<[u32; 4]>,
}

/// The looks of one class (see [`StarTable::class`]).
pub(crate) struct ClassStars<'a> {
    pieces: &'a [Piece],
}

impl StarTable {
    /// The table of `classes`, each looked at in its own order.
    pub(crate) fn new(mesh: &QuadMesh, around: &PointQuads, classes: &[Vec<u32>]) -> Self {
        let mut class_pieces = Vec::with_capacity(classes.len() + 1);
        class_pieces.push(0);
        for class in classes {
            let last = class_pieces.last().copied().unwrap_or(0);
            class_pieces.push(last + class.len().div_ceil(PIECE_LOOKS));
        }
        let runs: Vec<&[u32]> = classes
            .iter()
            .flat_map(|class| class.chunks(PIECE_LOOKS))
            .collect();
        let pieces = runs
            .into_par_iter()
            .map(|points| Piece::new(mesh, around, points))
            .collect();
        StarTable {
            pieces,
            class_pieces,
        }
    }

    /// The looks of class `c`.
    pub(crate) fn class(&self, c: usize) -> ClassStars<'_> {
        ClassStars {
            pieces: &self.pieces[self.class_pieces[c]..self.class_pieces[c + 1]],
        }
    }
}

impl Piece {
    fn new(mesh: &QuadMesh, around: &PointQuads, points: &[u32]) -> Self {
        let mut starts = Vec::with_capacity(points.len() + 1);
        let mut corners = Vec::with_capacity(4 * points.len());
        starts.push(0);
        for &v in points {
            corners.extend(around.corner_ids(&mesh.quads, v));
            // At most PIECE_LOOKS · (quads a point has): far below 2³².
            starts.push(corners.len() as u32);
        }
        Piece { starts, corners }
    }
}

impl ClassStars<'_> {
    /// The corner ids of the quads of the class's look `i`.
    #[inline]
    pub(crate) fn quads_of(&self, i: usize) -> &[[u32; 4]] {
        let piece = &self.pieces[i / PIECE_LOOKS];
        let k = i % PIECE_LOOKS;
        &piece.corners[piece.starts[k] as usize..piece.starts[k + 1] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_look_holds_its_points_quads_in_map_order() {
        // 71 × 71 points: a class of more than one piece.
        let mesh = crate::mesh::unit_grid(70, |_, _| false);
        let around = PointQuads::new(&mesh);
        let all: Vec<u32> = (0..mesh.points.len() as u32).collect();
        let classes = vec![
            all.iter()
                .copied()
                .filter(|v| v % 7 == 0)
                .collect::<Vec<_>>(),
            Vec::new(),
            all.iter().copied().filter(|v| v % 7 != 0).collect(),
        ];
        assert!(classes[2].len() > PIECE_LOOKS);
        let table = StarTable::new(&mesh, &around, &classes);
        for (c, class) in classes.iter().enumerate() {
            let stars = table.class(c);
            for (i, &v) in class.iter().enumerate() {
                let want: Vec<[u32; 4]> = around.corner_ids(&mesh.quads, v).collect();
                assert_eq!(stars.quads_of(i), want.as_slice(), "point {v}");
            }
        }
    }
}
