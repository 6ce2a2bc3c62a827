//! Random valid meshes: validate() accepts them and the face list has the
//! promised structure.
mod common;

use archmesh_writers::{CellZone, Mesh2d, Patch, PatchKind};
use common::{grid, Rng};
use proptest::prelude::*;

/// A jittered nx×ny grid keeping the cells whose bit is set in `mask`, with
/// random patch and zone assignment.
fn random_mesh(nx: usize, ny: usize, mask: u64, seed: u64, n_patch: u32, n_zone: u32) -> Mesh2d {
    let mut rng = Rng(seed);
    let mut pick = Rng(seed ^ 0xdead_beef);
    let mut zpick = Rng(seed.rotate_left(17));
    let keep = move |i: usize, j: usize| (mask >> ((j * nx + i) % 64)) & 1 == 1;
    let mut m = grid(
        nx,
        ny,
        0.5,
        0.2,
        &mut rng,
        &keep,
        &mut |_, _, _| (pick.next_u64() % n_patch as u64) as u32,
        &mut |_, _| (zpick.next_u64() % n_zone as u64) as u32,
    );
    m.patches = (0..n_patch)
        .map(|p| Patch {
            name: format!("patch_{p}"),
            kind: PatchKind::Wall,
        })
        .collect();
    m.zones = (0..n_zone)
        .map(|z| CellZone {
            name: format!("zone_{z}"),
        })
        .collect();
    m
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn random_grids_validate(
        nx in 1usize..9, ny in 1usize..9, mask in any::<u64>(), seed in any::<u64>(),
        n_patch in 1u32..5, n_zone in 1u32..4,
    ) {
        let m = random_mesh(nx, ny, mask | 1, seed, n_patch, n_zone);
        let fm = m.validate().map_err(|e| TestCaseError::fail(e.to_string()))?;
        face_list_structure(&m, &fm)?;
    }

    #[test]
    fn validate_never_panics_on_garbage(
        pts in proptest::collection::vec((-2.0f64..2.0, -2.0f64..2.0), 0..8),
        cells in proptest::collection::vec(proptest::array::uniform4(0u32..10), 0..4),
        bnd in proptest::collection::vec((0u32..10, 0u32..10, 0u32..3), 0..10),
    ) {
        let n = cells.len();
        let m = Mesh2d {
            points: pts.into_iter().map(|(x, y)| [x, y]).collect(),
            cells,
            cell_zone: vec![0; n],
            zones: vec![CellZone { name: "z".into() }],
            boundary: bnd
                .into_iter()
                .map(|(a, b, p)| archmesh_writers::BoundaryEdge { nodes: [a, b], patch: p })
                .collect(),
            patches: vec![Patch { name: "w".into(), kind: PatchKind::Wall }],
            cell_fields: vec![],
        };
        let _ = m.validate();
    }
}

/// The face list's promised structure: every cell edge once, internal
/// faces upper-triangular in (owner, neighbour) order, each patch
/// contiguous and in owner order, zones contiguous, faces counter-clockwise
/// around their owners.
fn face_list_structure(
    m: &Mesh2d,
    fm: &archmesh_writers::FaceMesh<'_>,
) -> Result<(), TestCaseError> {
    let nc = m.cells.len();
    prop_assert_eq!(4 * nc, 2 * fm.n_internal() + fm.boundary_faces().len());
    prop_assert_eq!(fm.boundary_faces().len(), m.boundary.len());
    // Upper-triangular internal faces, strictly ordered by (owner, neighbour).
    for f in fm.internal_faces() {
        let nb = f
            .neighbour_cell()
            .ok_or_else(|| TestCaseError::fail("internal face without neighbour"))?;
        prop_assert!(f.owner < nb);
    }
    let keys: Vec<_> = fm
        .internal_faces()
        .iter()
        .map(|f| (f.owner, f.neighbour_cell()))
        .collect();
    prop_assert!(keys.windows(2).all(|w| w[0] <= w[1]));
    // Patches contiguous, in order, each sorted by owner.
    let mut end = fm.n_internal();
    for p in 0..m.patches.len() {
        let r = fm.patch_range(p);
        prop_assert_eq!(r.start, end);
        end = r.end;
        let faces = fm.patch_faces(p);
        prop_assert!(faces.iter().all(|f| f.neighbour.is_none()));
        // By owner, then by the owner's local edge.
        let local = |f: &archmesh_writers::Face| {
            let v = fm.cell(f.owner);
            (0..4).position(|k| [v[k], v[(k + 1) % 4]] == f.nodes)
        };
        prop_assert!(faces
            .windows(2)
            .all(|w| (w[0].owner, local(&w[0])) < (w[1].owner, local(&w[1]))));
        let want = m.boundary.iter().filter(|e| e.patch as usize == p).count();
        prop_assert_eq!(faces.len(), want);
    }
    prop_assert_eq!(end, fm.faces().len());
    // Zones contiguous in writer numbering.
    for c in 0..nc as u32 {
        let z = fm.cell_zone(c) as usize;
        prop_assert!(fm.zone_cells(z).contains(&(c as usize)));
    }
    // Each face runs counter-clockwise around its owner: it is one of the
    // owner's own directed edges.
    for f in fm.faces() {
        let v = fm.cell(f.owner);
        let own = (0..4).any(|k| [v[k], v[(k + 1) % 4]] == f.nodes);
        prop_assert!(own, "face {:?} is not a CCW edge of its owner", f);
    }
    prop_assert!(fm.total_area() > 0.0);
    Ok(())
}

/// A grid large enough for several runs of the parallel face list (over
/// 8,192 points, over 4,096 cells), renumbered by random zones: the same
/// face list on 1, 2 and 3 threads, with the promised structure. Two
/// defects far apart are reported as the one a pass over the points meets
/// first, on any thread count.
#[test]
fn a_large_grid_gives_one_face_list_on_any_thread_count() {
    let m = random_mesh(130, 90, !0 ^ (1 << 37), 7, 3, 3);
    assert!(m.points.len() > 8192 && m.cells.len() > 4096);
    let on = |threads: usize, m: &Mesh2d| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            m.validate().map(|fm| {
                let ranges: Vec<_> = (0..m.patches.len()).map(|p| fm.patch_range(p)).collect();
                (fm.faces().to_vec(), fm.n_internal(), ranges)
            })
        })
    };
    let one = on(1, &m).expect("valid");
    assert_eq!(on(2, &m).expect("valid"), one);
    assert_eq!(on(3, &m).expect("valid"), one);
    let fm = m.validate().expect("valid");
    assert!(fm.is_renumbered());
    face_list_structure(&m, &fm).expect("structure");
    // Two boundary edges left out, one among the first points, one among
    // the last (found by the edge matching, in different runs of points):
    // the first is the error, whatever the thread count.
    let mut bad = m.clone();
    let last = bad.boundary.len() - 1;
    bad.boundary.remove(last);
    bad.boundary.remove(0);
    let err = |threads, m: &Mesh2d| on(threads, m).expect_err("refused").to_string();
    let mut only_first = m.clone();
    only_first.boundary.remove(0);
    let first = err(1, &only_first);
    assert!(first.contains("boundary"), "{first}");
    for threads in [1, 2, 3] {
        assert_eq!(err(threads, &bad), first, "{threads} thread(s)");
    }
}
