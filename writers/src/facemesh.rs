//! The validated, face-based view of a [`Mesh2d`] that every writer reads.

use crate::model::{Mesh2d, Patch};
use std::num::NonZeroU32;
use std::ops::Range;

/// One 2D face (an edge of the quad mesh).
///
/// `nodes[0] → nodes[1]` runs counter-clockwise around `owner`, so the owner
/// lies on the LEFT of the edge and the right-hand normal points away from it
/// (towards `neighbour`, or out of the domain on the boundary).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Face {
    /// Point indices into `Mesh2d::points`.
    pub nodes: [u32; 2],
    /// Owner cell, in [`FaceMesh`] cell numbering.
    pub owner: u32,
    /// Neighbour cell for an internal face, `None` on the boundary. It is
    /// always `> owner`, so never 0: the non-zero type lets the option take
    /// 4 bytes, and a face 16 (the face list is the largest list of the
    /// checks and the writes, two faces per cell).
    pub neighbour: Option<NonZeroU32>,
}

impl Face {
    /// The neighbour cell as a plain number (`None` on the boundary).
    #[inline]
    pub fn neighbour_cell(&self) -> Option<u32> {
        self.neighbour.map(NonZeroU32::get)
    }
}

/// A [`Mesh2d`] that passed [`Mesh2d::check`]: points, cells, boundary
/// references, zones, fields and names are consistent, and its cells are
/// numbered for the writers. What the writers that need no faces read
/// ([`crate::vtk::write_vtu`], [`crate::vtk::write_legacy_vtk`], the
/// polyMesh `points`); [`CellMesh::faces`] goes on to the face list.
///
/// **Cell numbering.** Writers number cells so that every cell zone is one
/// contiguous range, zones in the order of `Mesh2d::zones`. If `cell_zone` is
/// already non-decreasing this is the caller's own numbering; otherwise cells
/// are stably sorted by zone. Use [`CellMesh::original_cell`] /
/// [`CellMesh::in_cell_order`] to translate. Point numbering is never changed.
#[derive(Debug, Clone)]
pub struct CellMesh<'m> {
    pub(crate) mesh: &'m Mesh2d,
    /// `Some((order, rank))` when cells were renumbered: `order[new] = old`,
    /// `rank[old] = new`. `None` means identity.
    pub(crate) renumber: Option<(Vec<u32>, Vec<u32>)>,
    /// `zones.len() + 1` cell indices (new numbering).
    pub(crate) zone_starts: Vec<usize>,
}

/// A [`Mesh2d`] that passed [`Mesh2d::validate`] (or [`CellMesh::faces`]),
/// with its face list: what every writer can read. It is its
/// [`CellMesh`] (through `Deref`) plus the faces.
///
/// **Face order.** Internal faces first, sorted by (owner, neighbour) with
/// owner < neighbour (OpenFOAM's upper-triangular order); then boundary faces,
/// contiguous per patch in the order of `Mesh2d::patches`, each patch's faces
/// sorted by owner (then by the owner's local edge index).
#[derive(Debug, Clone)]
pub struct FaceMesh<'m> {
    pub(crate) cells: CellMesh<'m>,
    pub(crate) faces: Vec<Face>,
    pub(crate) n_internal: usize,
    /// `patches.len() + 1` absolute face indices.
    pub(crate) patch_starts: Vec<usize>,
}

impl<'m> std::ops::Deref for FaceMesh<'m> {
    type Target = CellMesh<'m>;

    fn deref(&self) -> &CellMesh<'m> {
        &self.cells
    }
}

impl<'m> CellMesh<'m> {
    /// The mesh this view was built from.
    pub fn mesh(&self) -> &'m Mesh2d {
        self.mesh
    }

    pub fn n_points(&self) -> usize {
        self.mesh.points.len()
    }

    pub fn n_cells(&self) -> usize {
        self.mesh.cells.len()
    }

    /// Point `i`, metres.
    pub fn point(&self, i: u32) -> [f64; 2] {
        self.mesh.points[i as usize]
    }

    /// Index into `Mesh2d::cells` of cell `new` (writer numbering).
    pub fn original_cell(&self, new: u32) -> u32 {
        match &self.renumber {
            Some((order, _)) => order[new as usize],
            None => new,
        }
    }

    /// Writer number of `Mesh2d::cells[old]`.
    pub fn cell_number(&self, old: u32) -> u32 {
        match &self.renumber {
            Some((_, rank)) => rank[old as usize],
            None => old,
        }
    }

    /// Whether writer numbering differs from the caller's numbering.
    pub fn is_renumbered(&self) -> bool {
        self.renumber.is_some()
    }

    /// Vertices (counter-clockwise) of cell `new` in writer numbering.
    pub fn cell(&self, new: u32) -> [u32; 4] {
        self.mesh.cells[self.original_cell(new) as usize]
    }

    /// Zone index of cell `new` in writer numbering.
    pub fn cell_zone(&self, new: u32) -> u32 {
        self.mesh.cell_zone[self.original_cell(new) as usize]
    }

    /// Cells (writer numbering) in zone `z`, one contiguous range.
    pub fn zone_cells(&self, z: usize) -> Range<usize> {
        self.zone_starts[z]..self.zone_starts[z + 1]
    }

    /// Reorders a per-cell array given in the caller's numbering (e.g.
    /// `CellField::values`) into writer numbering. `per_cell.len()` must equal
    /// the cell count (validate checks this for `cell_fields`).
    pub fn in_cell_order<T: Copy>(&self, per_cell: &[T]) -> Vec<T> {
        match &self.renumber {
            Some((order, _)) => order.iter().map(|&o| per_cell[o as usize]).collect(),
            None => per_cell.to_vec(),
        }
    }

    pub fn patches(&self) -> &'m [Patch] {
        &self.mesh.patches
    }

    /// Total cell area, m². Handy for cross-checking readers.
    pub fn total_area(&self) -> f64 {
        let pts = &self.mesh.points;
        self.mesh.cells.iter().map(|c| quad_area(pts, c)).sum()
    }
}

impl FaceMesh<'_> {
    /// All faces: internal, then boundary by patch.
    pub fn faces(&self) -> &[Face] {
        &self.faces
    }

    pub fn n_internal(&self) -> usize {
        self.n_internal
    }

    pub fn internal_faces(&self) -> &[Face] {
        &self.faces[..self.n_internal]
    }

    pub fn boundary_faces(&self) -> &[Face] {
        &self.faces[self.n_internal..]
    }

    /// Absolute face indices of patch `p`.
    pub fn patch_range(&self, p: usize) -> Range<usize> {
        self.patch_starts[p]..self.patch_starts[p + 1]
    }

    pub fn patch_faces(&self, p: usize) -> &[Face] {
        &self.faces[self.patch_range(p)]
    }
}

/// Signed area of a quad (shoelace), m²; positive when counter-clockwise.
/// Coordinates are taken relative to the first vertex to limit cancellation
/// far from the origin.
pub(crate) fn quad_area(points: &[[f64; 2]], c: &[u32; 4]) -> f64 {
    let o = points[c[0] as usize];
    let rel = |k: usize| {
        let p = points[c[k] as usize];
        [p[0] - o[0], p[1] - o[1]]
    };
    let (p1, p2, p3) = (rel(1), rel(2), rel(3));
    // Shoelace with p0 = origin: the quad is the two triangles (0,1,2), (0,2,3).
    0.5 * ((p1[0] * p2[1] - p2[0] * p1[1]) + (p2[0] * p3[1] - p3[0] * p2[1]))
}

// The face list holds two faces per cell: keep a face at 16 bytes.
const _: () = assert!(std::mem::size_of::<Face>() == 16);
