//! [`Mesh2d::validate`]: every consistency check, run once, producing the
//! [`FaceMesh`] all writers read; in two steps, [`Mesh2d::check`] (all but
//! the edges, giving the [`CellMesh`] the writers without faces read) and
//! [`CellMesh::faces`] (the edges and the face list).
//!
//! Edge matching avoids hashing: half-edges are bucketed by their lower point
//! index with a counting sort (O(n)), and each bucket, a handful of entries
//! in a quad mesh, is sorted by the higher point index and entry, a total
//! order. Both that and the face emission run on rayon's pool over runs of
//! points and cells; what each run writes is fixed before it starts, so the
//! face list is the same on any number of threads.

use crate::error::ModelError;
use crate::facemesh::{quad_area, CellMesh, Face, FaceMesh};
use crate::model::Mesh2d;
use crate::names::check_names;
use rayon::prelude::*;
use std::num::NonZeroU32;
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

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
    /// empty unless the cells were renumbered), so writers may read this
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
    let lower = |e: u32| {
        let [a, b] = entry_nodes(m, e);
        a.min(b) as usize
    };
    // Counting sort of entries by their lower point index, on one thread:
    // as atomic counters on rayon's pool it took 2.4 times as long on one
    // thread and 1.5 times on two (a locked add is several times a plain one).
    let mut start = vec![0u32; np + 1];
    for e in 0..n_entries as u32 {
        start[lower(e) + 1] += 1;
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
        let slot = &mut fill[lower(e)];
        bucket[*slot as usize] = e;
        *slot += 1;
    }
    drop(fill);
    let link = Links::new(4 * m.cells.len());
    // Each run of points sorts and links its own buckets (a contiguous
    // slice); every half-edge is linked by the one group that holds it.
    // The runs' results in point order: the first error is the one a
    // single pass over the points meets first.
    let runs = point_runs(&start, &mut bucket);
    let results: Vec<Result<(), ModelError>> = runs
        .into_par_iter()
        .map(|(points, slots)| link_run(m, &start, points, slots, &link))
        .collect();
    results.into_iter().collect::<Result<(), ModelError>>()?;
    Ok(link.into_plain())
}

/// Points per run of the edge linking: a run's buckets are a few tens of
/// kilobytes of entries, enough to outweigh a task.
const POINT_RUN: usize = 1 << 13;

/// The runs of [`POINT_RUN`] points, each with its buckets' slice of
/// `bucket` (`start` holds each point's first slot).
fn point_runs<'b>(
    start: &[u32],
    bucket: &'b mut [u32],
) -> Vec<(std::ops::Range<usize>, &'b mut [u32])> {
    let np = start.len() - 1;
    let mut runs = Vec::with_capacity(np.div_ceil(POINT_RUN));
    let mut rest = bucket;
    let mut p = 0;
    while p < np {
        let end = (p + POINT_RUN).min(np);
        let (slots, tail) = rest.split_at_mut((start[end] - start[p]) as usize);
        runs.push((p..end, slots));
        rest = tail;
        p = end;
    }
    runs
}

/// Sorts and links the buckets of `points` (`slots`: their entries, from
/// `start[points.start]` on).
fn link_run(
    m: &Mesh2d,
    start: &[u32],
    points: std::ops::Range<usize>,
    slots: &mut [u32],
    link: &Links,
) -> Result<(), ModelError> {
    let higher = |e: u32| {
        let [a, b] = entry_nodes(m, e);
        a.max(b)
    };
    let base = start[points.start];
    for p in points {
        let slots = &mut slots[(start[p] - base) as usize..(start[p + 1] - base) as usize];
        slots.sort_unstable_by_key(|&e| (higher(e), e));
        for same in slots.chunk_by(|&x, &y| higher(x) == higher(y)) {
            if !link_pair(m, same, link) {
                link_group(m, same, link)?;
            }
        }
    }
    Ok(())
}

/// The half-edge link table, written by many threads at once: each entry
/// by exactly one edge's group, so the table is the same in any order.
struct Links(Vec<AtomicU32>);

impl Links {
    fn new(n: usize) -> Self {
        // Filled on the pool: the table's pages fault in on both threads.
        Links(
            (0..n)
                .into_par_iter()
                .map(|_| AtomicU32::new(UNLINKED))
                .collect(),
        )
    }

    fn set(&self, at: u32, to: u32) {
        self.0[at as usize].store(to, Relaxed);
    }

    fn into_plain(self) -> Vec<u32> {
        into_plain(self.0)
    }
}

/// The values, in the atomics' own allocation (a map between types of one
/// size collects in place).
fn into_plain(v: Vec<AtomicU32>) -> Vec<u32> {
    v.into_iter().map(AtomicU32::into_inner).collect()
}

/// Fast path for the two valid cases, a well-formed interior pair or a cell
/// edge with its boundary entry; anything else goes to [`link_group`].
#[inline]
fn link_pair(m: &Mesh2d, same: &[u32], link: &Links) -> bool {
    let nhe = 4 * m.cells.len() as u32;
    // Sorted by entry: h1 < h2, and h1 is a cell half-edge if any is.
    let &[h1, h2] = same else { return false };
    if h1 >= nhe {
        return false;
    }
    let (n1, n2) = (entry_nodes(m, h1), entry_nodes(m, h2));
    if h2 < nhe && n1[0] == n2[1] {
        link.set(h1, h2);
        link.set(h2, h1);
        true
    } else if h2 >= nhe && n1 == n2 {
        link.set(h1, h2);
        true
    } else {
        false
    }
}

/// Classifies all entries on one undirected edge (sorted: cell half-edges
/// before boundary entries) and links them, or reports why they cannot be.
fn link_group(m: &Mesh2d, group: &[u32], link: &Links) -> Result<(), ModelError> {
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
            link.set(*h, *b);
        }
        ([h1, h2], []) => {
            link.set(*h1, *h2);
            link.set(*h2, *h1);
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
    let n_cells = m.cells.len();
    let n_bnd = m.boundary.len();
    let n_int = (link.len() - n_bnd) / 2;
    let n_patches = m.patches.len();
    let cells = &fm.cells;
    // Each run of cells (new numbering) counts its faces, internal and per
    // patch; prefix sums give every run its slice of each part, and the
    // runs fill their slices at once, each in the order one pass over the
    // cells would.
    let runs: Vec<std::ops::Range<u32>> = (0..n_cells.div_ceil(CELL_RUN))
        .map(|r| (r * CELL_RUN) as u32..((r + 1) * CELL_RUN).min(n_cells) as u32)
        .collect();
    let counts: Vec<(usize, Vec<usize>)> = runs
        .par_iter()
        .map(|cells_of_run| {
            let mut per_patch = vec![0usize; n_patches];
            let mut internal = 0;
            for_each_side(cells, link, cells_of_run.clone(), |_, side| match side {
                Side::Internal => internal += 1,
                Side::Boundary(patch) => per_patch[patch] += 1,
                Side::Behind => {}
            });
            (internal, per_patch)
        })
        .collect();
    let mut patch_starts = vec![n_int; n_patches + 1];
    for (p, count) in (0..n_patches).map(|p| (p, counts.iter().map(|c| c.1[p]).sum::<usize>())) {
        patch_starts[p + 1] = patch_starts[p] + count;
    }
    let blank = Face {
        nodes: [0, 0],
        owner: 0,
        neighbour: None,
    };
    // Filled on the pool, so that its pages fault in on every thread (a
    // face is 16 bytes: 40 MB at a million quads).
    let mut faces: Vec<Face> = (0..n_int + n_bnd).into_par_iter().map(|_| blank).collect();
    let (internal, boundary) = faces.split_at_mut(n_int);
    let mut shares: Vec<(&mut [Face], Vec<&mut [Face]>)> = Vec::with_capacity(runs.len());
    let mut rest = internal;
    for (n, _) in &counts {
        let (mine, tail) = std::mem::take(&mut rest).split_at_mut(*n);
        shares.push((mine, Vec::with_capacity(n_patches)));
        rest = tail;
    }
    // Patch by patch, each run's faces of that patch in run order.
    let mut rest = boundary;
    for p in 0..n_patches {
        for (share, (_, per_patch)) in shares.iter_mut().zip(&counts) {
            let (mine, tail) = std::mem::take(&mut rest).split_at_mut(per_patch[p]);
            share.1.push(mine);
            rest = tail;
        }
    }
    shares
        .into_par_iter()
        .zip(runs)
        .for_each(|((internal, mut per_patch), cells_of_run)| {
            let (mut next, mut fill) = (0, vec![0usize; n_patches]);
            for_each_side(cells, link, cells_of_run, |face, side| match side {
                Side::Internal => {
                    internal[next] = face;
                    next += 1;
                }
                Side::Boundary(patch) => {
                    per_patch[patch][fill[patch]] = face;
                    fill[patch] += 1;
                }
                Side::Behind => {}
            });
            // The owners come in order, each with at most four faces: a
            // stable sort of the run by (owner, neighbour) orders each
            // owner's faces by neighbour and moves nothing else.
            internal.sort_by_key(|f| (f.owner, f.neighbour));
        });
    debug_assert_eq!(patch_starts[n_patches], n_int + n_bnd);
    fm.n_internal = n_int;
    fm.faces = faces;
    fm.patch_starts = patch_starts;
}

/// Cells per run of [`build_faces`].
const CELL_RUN: usize = 1 << 12;

/// What a cell's side is in the face list.
enum Side {
    /// An internal face this cell owns (its neighbour has the higher new number).
    Internal,
    /// A boundary face on this patch.
    Boundary(usize),
    /// An internal face the neighbour owns (listed with it).
    Behind,
}

/// Every side of the cells `new` (new numbering), in order: the face it
/// would be (owner, nodes, neighbour) and what kind of side it is.
fn for_each_side(
    cells: &CellMesh<'_>,
    link: &[u32],
    new: std::ops::Range<u32>,
    mut side: impl FnMut(Face, Side),
) {
    let m = cells.mesh;
    let nhe = 4 * m.cells.len() as u32;
    for new in new {
        let old = cells.original_cell(new);
        for k in 0..4 {
            let he = old * 4 + k;
            let nodes = entry_nodes(m, he);
            let partner = link[he as usize];
            if partner >= nhe {
                let patch = m.boundary[(partner - nhe) as usize].patch as usize;
                let face = Face {
                    nodes,
                    owner: new,
                    neighbour: None,
                };
                side(face, Side::Boundary(patch));
            } else {
                let nb = cells.cell_number(partner / 4);
                let face = Face {
                    nodes,
                    owner: new,
                    // nb > new ≥ 0, so never None where it is kept.
                    neighbour: NonZeroU32::new(nb),
                };
                side(
                    face,
                    if nb > new {
                        Side::Internal
                    } else {
                        Side::Behind
                    },
                );
            }
        }
    }
}
