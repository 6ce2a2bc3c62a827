//! [`Mesh2d::validate`]: every consistency check, run once, producing the
//! [`FaceMesh`] all writers read; in two steps, [`Mesh2d::check`] (all but
//! the edges, giving the [`CellMesh`] the writers without faces read) and
//! [`CellMesh::faces`] (the edges and the face list).
//!
//! Edge matching avoids hashing: half-edges are bucketed by their lower point
//! index with a counting sort (O(n), deterministic), and each bucket, a
//! handful of entries in a quad mesh, is sorted by the higher point index.

use crate::error::ModelError;
use crate::facemesh::{quad_area, CellMesh, Face, FaceMesh};
use crate::model::Mesh2d;
use crate::names::check_names;
use std::num::NonZeroU32;

/// Largest index any writer can express: OpenFOAM and binary Fluent use
/// 32-bit signed labels, and the extruded OpenFOAM mesh doubles the points.
const MAX_LABEL: usize = i32::MAX as usize;

/// Marks "no partner found yet" in the half-edge link table.
const UNLINKED: u32 = u32::MAX;

impl Mesh2d {
    /// Checks the whole model and builds the face list. Run once, before any
    /// writer; a returned [`FaceMesh`] is guaranteed consistent, so writers
    /// need no checks of their own.
    ///
    /// Requirements: at least one cell; finite coordinates; every point used
    /// by a cell; quads with four distinct, in-range vertices and positive
    /// (counter-clockwise) area; every edge shared by two cells runs in
    /// opposite directions in them; every other cell edge listed exactly once
    /// in `boundary`, in the cell's counter-clockwise direction, with a valid
    /// patch; one in-range zone per cell; field lengths equal the cell count;
    /// names valid and unique (see [`ModelError::InvalidName`]).
    pub fn validate(&self) -> Result<FaceMesh<'_>, ModelError> {
        self.check()?.faces()
    }

    /// Every check of [`Mesh2d::validate`] but the edges' (each edge shared
    /// by two cells in opposite directions, the others listed in
    /// `boundary`), and the writers' cell numbering. The cheap part: the
    /// edges are most of the time.
    pub fn check(&self) -> Result<CellMesh<'_>, ModelError> {
        check_sizes(self)?;
        check_points(self)?;
        check_names(self)?;
        check_cells(self)?;
        check_boundary_refs(self)?;
        check_zones_and_fields(self)?;
        let (renumber, zone_starts) = zone_numbering(self);
        Ok(CellMesh {
            mesh: self,
            renumber,
            zone_starts,
        })
    }
}

impl<'m> CellMesh<'m> {
    /// The edge checks and the face list: with [`Mesh2d::check`], the
    /// whole of [`Mesh2d::validate`]. The cell numbering is copied (it is
    /// empty unless the cells were renumbered), so writers can read this
    /// mesh while its faces are built.
    pub fn faces(&self) -> Result<FaceMesh<'m>, ModelError> {
        let link = match_edges(self.mesh)?;
        let mut fm = FaceMesh {
            cells: self.clone(),
            faces: Vec::new(),
            n_internal: 0,
            patch_starts: Vec::new(),
        };
        build_faces(&mut fm, &link);
        Ok(fm)
    }
}

fn too_large(what: &'static str, count: usize, max: usize) -> Result<(), ModelError> {
    if count > max {
        Err(ModelError::TooLarge { what, count, max })
    } else {
        Ok(())
    }
}

fn check_sizes(m: &Mesh2d) -> Result<(), ModelError> {
    if m.cells.is_empty() {
        return Err(ModelError::NoCells);
    }
    too_large("points", m.points.len(), MAX_LABEL / 2)?;
    // OpenFOAM faces = edges + 2 per cell, edges = (4 per cell + boundary
    // edges) / 2; the binary faces list offsets up to 4 per face. With
    // both counts below MAX_LABEL / 24 that stays below 36/48 of it.
    too_large("cells", m.cells.len(), MAX_LABEL / 24)?;
    too_large("boundary edges", m.boundary.len(), MAX_LABEL / 24)?;
    too_large("patches", m.patches.len(), 10_000)?;
    too_large("zones", m.zones.len(), 10_000)
}

fn check_points(m: &Mesh2d) -> Result<(), ModelError> {
    match m
        .points
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        Some(i) => Err(ModelError::NonFinitePoint { point: i as u32 }),
        None => Ok(()),
    }
}

fn check_cells(m: &Mesh2d) -> Result<(), ModelError> {
    let np = m.points.len();
    let mut used = vec![false; np];
    for (ci, c) in m.cells.iter().enumerate() {
        let cell = ci as u32;
        for (k, &p) in c.iter().enumerate() {
            if p as usize >= np {
                return Err(ModelError::CellPointOutOfRange { cell, point: p });
            }
            if c[..k].contains(&p) {
                return Err(ModelError::RepeatedCellPoint { cell, point: p });
            }
            used[p as usize] = true;
        }
        let area = quad_area(&m.points, c);
        // NaN cannot come from finite points, but excluding it is free.
        if area <= 0.0 || area.is_nan() {
            return Err(ModelError::NonPositiveArea { cell, area });
        }
    }
    match used.iter().position(|&u| !u) {
        Some(p) => Err(ModelError::UnusedPoint { point: p as u32 }),
        None => Ok(()),
    }
}

fn check_boundary_refs(m: &Mesh2d) -> Result<(), ModelError> {
    let np = m.points.len();
    for (ei, e) in m.boundary.iter().enumerate() {
        let edge = ei as u32;
        if let Some(&point) = e.nodes.iter().find(|&&p| p as usize >= np) {
            return Err(ModelError::BoundaryPointOutOfRange { edge, point });
        }
        if e.patch as usize >= m.patches.len() {
            return Err(ModelError::BadPatchIndex {
                edge,
                patch: e.patch,
            });
        }
    }
    Ok(())
}

fn check_zones_and_fields(m: &Mesh2d) -> Result<(), ModelError> {
    let n = m.cells.len();
    if m.cell_zone.len() != n {
        return Err(ModelError::CellZoneLength {
            expected: n,
            found: m.cell_zone.len(),
        });
    }
    if let Some(ci) = m
        .cell_zone
        .iter()
        .position(|&z| z as usize >= m.zones.len())
    {
        return Err(ModelError::BadZoneIndex {
            cell: ci as u32,
            zone: m.cell_zone[ci],
        });
    }
    match m.cell_fields.iter().find(|f| f.values.len() != n) {
        Some(f) => Err(ModelError::FieldLength {
            field: f.name.clone(),
            expected: n,
            found: f.values.len(),
        }),
        None => Ok(()),
    }
}

/// Endpoints of entry `e`: half-edge `e < 4·cells` is local edge `e % 4` of
/// cell `e / 4`; entry `4·cells + j` is `boundary[j]`.
fn entry_nodes(m: &Mesh2d, e: u32) -> [u32; 2] {
    let nhe = 4 * m.cells.len() as u32;
    if e < nhe {
        let c = &m.cells[(e / 4) as usize];
        let k = (e % 4) as usize;
        [c[k], c[(k + 1) % 4]]
    } else {
        m.boundary[(e - nhe) as usize].nodes
    }
}

/// Pairs every cell half-edge with its partner. Returns `link[he]`: the
/// opposite half-edge (`< 4·cells`) or the boundary entry (`4·cells + j`).
fn match_edges(m: &Mesh2d) -> Result<Vec<u32>, ModelError> {
    let n_entries = 4 * m.cells.len() + m.boundary.len();
    let np = m.points.len();
    // Counting sort of entries by their lower point index.
    let mut start = vec![0u32; np + 1];
    for e in 0..n_entries as u32 {
        let [a, b] = entry_nodes(m, e);
        start[a.min(b) as usize + 1] += 1;
    }
    for p in 0..np {
        start[p + 1] += start[p];
    }
    let mut fill = start.clone();
    // A bucket holds bare entry numbers (4 bytes each, not a packed 8-byte
    // key: this list is the face list's largest transient) and is sorted by
    // the other endpoint, then by entry.
    let mut bucket = vec![0u32; n_entries];
    for e in 0..n_entries as u32 {
        let [a, b] = entry_nodes(m, e);
        let slot = &mut fill[a.min(b) as usize];
        bucket[*slot as usize] = e;
        *slot += 1;
    }
    drop(fill);
    let higher = |e: u32| {
        let [a, b] = entry_nodes(m, e);
        a.max(b)
    };
    let mut link = vec![UNLINKED; 4 * m.cells.len()];
    for p in 0..np {
        let slots = &mut bucket[start[p] as usize..start[p + 1] as usize];
        slots.sort_unstable_by_key(|&e| (higher(e), e));
        for same in slots.chunk_by(|&x, &y| higher(x) == higher(y)) {
            if !link_pair(m, same, &mut link) {
                link_group(m, same, &mut link)?;
            }
        }
    }
    Ok(link)
}

/// Fast path for the two valid cases, a well-formed interior pair or a cell
/// edge with its boundary entry; anything else goes to [`link_group`].
#[inline]
fn link_pair(m: &Mesh2d, same: &[u32], link: &mut [u32]) -> bool {
    let nhe = 4 * m.cells.len() as u32;
    // Sorted by entry: h1 < h2, and h1 is a cell half-edge if any is.
    let &[h1, h2] = same else { return false };
    if h1 >= nhe {
        return false;
    }
    let (n1, n2) = (entry_nodes(m, h1), entry_nodes(m, h2));
    if h2 < nhe && n1[0] == n2[1] {
        link[h1 as usize] = h2;
        link[h2 as usize] = h1;
        true
    } else if h2 >= nhe && n1 == n2 {
        link[h1 as usize] = h2;
        true
    } else {
        false
    }
}

/// Classifies all entries on one undirected edge (sorted: cell half-edges
/// before boundary entries) and links them, or reports why they cannot be.
fn link_group(m: &Mesh2d, group: &[u32], link: &mut [u32]) -> Result<(), ModelError> {
    let nhe = 4 * m.cells.len() as u32;
    let n_cell = group.iter().take_while(|&&e| e < nhe).count();
    let (cells, bnd) = group.split_at(n_cell);
    let nodes = entry_nodes(m, group[0]);
    let cell_of = |e: u32| e / 4;
    if bnd.len() >= 2 {
        return Err(ModelError::DuplicateBoundaryEdge {
            edges: [bnd[0] - nhe, bnd[1] - nhe],
            nodes: entry_nodes(m, bnd[0]),
        });
    }
    if cells.len() > 2 {
        return Err(ModelError::NonManifoldEdge {
            nodes,
            cells: cells.iter().map(|&h| cell_of(h)).collect(),
        });
    }
    // Two cells along one edge in one direction (a reversed or duplicated
    // cell) is the more telling diagnosis even if a boundary entry exists.
    if let [h1, h2] = cells {
        if entry_nodes(m, *h1) == entry_nodes(m, *h2) {
            return Err(ModelError::InconsistentOrientation {
                nodes,
                cells: [cell_of(*h1), cell_of(*h2)],
            });
        }
    }
    match (cells, bnd) {
        ([h], [b]) => {
            if entry_nodes(m, *h) != entry_nodes(m, *b) {
                return Err(ModelError::ReversedBoundaryEdge {
                    edge: b - nhe,
                    cell: cell_of(*h),
                    nodes: entry_nodes(m, *b),
                });
            }
            link[*h as usize] = *b;
        }
        ([h1, h2], []) => {
            link[*h1 as usize] = *h2;
            link[*h2 as usize] = *h1;
        }
        ([h], []) => {
            return Err(ModelError::MissingBoundaryEdge {
                cell: cell_of(*h),
                nodes: entry_nodes(m, *h),
            })
        }
        ([], [b]) => {
            return Err(ModelError::StrayBoundaryEdge {
                edge: b - nhe,
                nodes: entry_nodes(m, *b),
            })
        }
        ([h1, h2], [b]) => {
            return Err(ModelError::InteriorBoundaryEdge {
                edge: b - nhe,
                nodes: entry_nodes(m, *b),
                cells: [cell_of(*h1), cell_of(*h2)],
            })
        }
        // Covered above: >= 2 boundary entries or > 2 cells.
        _ => {
            return Err(ModelError::NonManifoldEdge {
                nodes,
                cells: cells.iter().map(|&h| cell_of(h)).collect(),
            })
        }
    }
    Ok(())
}

/// Writer cell numbering: identity if `cell_zone` is non-decreasing, else a
/// stable counting sort by zone. Returns the renumbering and zone ranges.
#[allow(clippy::type_complexity)]
fn zone_numbering(m: &Mesh2d) -> (Option<(Vec<u32>, Vec<u32>)>, Vec<usize>) {
    let mut starts = vec![0usize; m.zones.len() + 1];
    for &z in &m.cell_zone {
        starts[z as usize + 1] += 1;
    }
    for z in 0..m.zones.len() {
        starts[z + 1] += starts[z];
    }
    if m.cell_zone.windows(2).all(|w| w[0] <= w[1]) {
        return (None, starts);
    }
    let mut fill = starts.clone();
    let mut order = vec![0u32; m.cells.len()];
    let mut rank = vec![0u32; m.cells.len()];
    for (old, &z) in m.cell_zone.iter().enumerate() {
        let new = fill[z as usize];
        fill[z as usize] += 1;
        order[new] = old as u32;
        rank[old] = new as u32;
    }
    (Some((order, rank)), starts)
}

/// Emits internal faces in (owner, neighbour) order, then boundary faces
/// bucketed by patch, each bucket in (owner, local edge) order.
fn build_faces(fm: &mut FaceMesh<'_>, link: &[u32]) {
    let m = fm.cells.mesh;
    let nhe = 4 * m.cells.len() as u32;
    let n_bnd = m.boundary.len();
    let n_int = (link.len() - n_bnd) / 2;
    let mut faces = Vec::with_capacity(n_int + n_bnd);
    // Patch buckets laid out after the internal faces.
    let mut patch_starts = vec![0usize; m.patches.len() + 1];
    for e in &m.boundary {
        patch_starts[e.patch as usize + 1] += 1;
    }
    patch_starts[0] = n_int;
    for p in 0..m.patches.len() {
        patch_starts[p + 1] += patch_starts[p];
    }
    let mut boundary = vec![
        Face {
            nodes: [0, 0],
            owner: 0,
            neighbour: None
        };
        n_bnd
    ];
    let mut fill: Vec<usize> = patch_starts.iter().map(|s| s - n_int).collect();
    for new in 0..m.cells.len() as u32 {
        let old = fm.original_cell(new);
        let first = faces.len();
        for k in 0..4 {
            let he = old * 4 + k;
            let nodes = entry_nodes(m, he);
            let partner = link[he as usize];
            if partner >= nhe {
                let patch = m.boundary[(partner - nhe) as usize].patch as usize;
                boundary[fill[patch]] = Face {
                    nodes,
                    owner: new,
                    neighbour: None,
                };
                fill[patch] += 1;
            } else {
                let nb = fm.cell_number(partner / 4);
                if nb > new {
                    faces.push(Face {
                        nodes,
                        owner: new,
                        // nb > new ≥ 0, so never None.
                        neighbour: NonZeroU32::new(nb),
                    });
                }
            }
        }
        // At most four faces per owner: a tiny stable sort by neighbour.
        faces[first..].sort_by_key(|f| f.neighbour);
    }
    fm.n_internal = faces.len();
    faces.extend_from_slice(&boundary);
    fm.faces = faces;
    fm.patch_starts = patch_starts;
}
