//! validate() must reject each kind of defect with the right variant.
mod common;

use archmesh_writers::{BoundaryEdge, CellZone, ModelError, Patch, PatchKind};
use common::two_quads;

fn err(m: archmesh_writers::Mesh2d) -> ModelError {
    m.validate().expect_err("mesh should be rejected")
}

#[test]
fn good_mesh_passes() {
    let m = two_quads();
    let fm = m.validate().expect("valid");
    assert_eq!(fm.n_internal(), 1);
    assert_eq!(fm.faces().len(), 7);
    assert!((fm.total_area() - 2.0).abs() < 1e-12);
}

#[test]
fn reversed_cell() {
    let mut m = two_quads();
    m.cells[1] = [1, 4, 5, 2];
    assert!(matches!(
        err(m),
        ModelError::NonPositiveArea { cell: 1, .. }
    ));
}

#[test]
fn missing_boundary_edge() {
    let mut m = two_quads();
    m.boundary.retain(|e| e.nodes != [2, 5]);
    assert_eq!(
        err(m),
        ModelError::MissingBoundaryEdge {
            cell: 1,
            nodes: [2, 5]
        }
    );
}

#[test]
fn duplicate_boundary_edge() {
    let mut m = two_quads();
    m.boundary.push(BoundaryEdge {
        nodes: [2, 5],
        patch: 0,
    });
    assert_eq!(
        err(m),
        ModelError::DuplicateBoundaryEdge {
            edges: [5, 6],
            nodes: [2, 5]
        }
    );
}

#[test]
fn interior_edge_listed_as_boundary() {
    let mut m = two_quads();
    m.boundary.push(BoundaryEdge {
        nodes: [1, 4],
        patch: 0,
    });
    assert!(matches!(
        err(m),
        ModelError::InteriorBoundaryEdge {
            edge: 6,
            cells: [0, 1],
            ..
        }
    ));
}

#[test]
fn duplicate_cell_is_non_manifold() {
    let mut m = two_quads();
    m.cells.push(m.cells[0]);
    m.cell_zone.push(0);
    m.cell_fields.clear();
    // The copy runs along edge 1→4 in the same direction as cell 0, and its
    // outer edges are shared too: some edge reports the conflict first.
    assert!(matches!(
        err(m),
        ModelError::InconsistentOrientation { cells: [0, 2], .. }
    ));
}

#[test]
fn reversed_boundary_edge() {
    let mut m = two_quads();
    m.boundary[5].nodes = [5, 2];
    assert_eq!(
        err(m),
        ModelError::ReversedBoundaryEdge {
            edge: 5,
            cell: 1,
            nodes: [5, 2]
        }
    );
}

#[test]
fn stray_boundary_edge() {
    let mut m = two_quads();
    m.boundary.push(BoundaryEdge {
        nodes: [0, 5],
        patch: 0,
    });
    assert!(matches!(
        err(m),
        ModelError::StrayBoundaryEdge { edge: 6, .. }
    ));
}

#[test]
fn bad_patch_index() {
    let mut m = two_quads();
    m.boundary[2].patch = 7;
    assert_eq!(err(m), ModelError::BadPatchIndex { edge: 2, patch: 7 });
}

#[test]
fn duplicate_names() {
    let mut m = two_quads();
    m.patches[2].name = "inlet".into();
    assert_eq!(
        err(m),
        ModelError::DuplicateName {
            name: "inlet".into()
        }
    );
    let mut m = two_quads();
    m.zones[0].name = "walls".into();
    assert!(matches!(err(m), ModelError::DuplicateName { .. }));
}

#[test]
fn invalid_and_reserved_names() {
    for bad in ["", "has space", "paren(", "1st", "tab\t"] {
        let mut m = two_quads();
        m.patches[0].name = bad.into();
        assert!(
            matches!(err(m), ModelError::InvalidName { what: "patch", .. }),
            "{bad:?}"
        );
    }
    let mut m = two_quads();
    m.patches.push(Patch {
        name: "frontAndBack".into(),
        kind: PatchKind::Wall,
    });
    assert!(matches!(err(m), ModelError::ReservedName { .. }));
}

#[test]
fn cell_point_out_of_range_and_repeated() {
    let mut m = two_quads();
    m.cells[0][2] = 99;
    assert_eq!(
        err(m),
        ModelError::CellPointOutOfRange { cell: 0, point: 99 }
    );
    let mut m = two_quads();
    m.cells[0] = [0, 1, 4, 1];
    assert_eq!(err(m), ModelError::RepeatedCellPoint { cell: 0, point: 1 });
}

#[test]
fn zones_fields_points() {
    let mut m = two_quads();
    m.cell_zone.pop();
    assert!(matches!(err(m), ModelError::CellZoneLength { .. }));
    let mut m = two_quads();
    m.cell_zone[1] = 3;
    assert_eq!(err(m), ModelError::BadZoneIndex { cell: 1, zone: 3 });
    let mut m = two_quads();
    m.cell_fields[0].values.push(0.0);
    assert!(matches!(err(m), ModelError::FieldLength { .. }));
    let mut m = two_quads();
    m.points[3][1] = f64::NAN;
    assert_eq!(err(m), ModelError::NonFinitePoint { point: 3 });
    let mut m = two_quads();
    m.points.push([5.0, 5.0]);
    assert_eq!(err(m), ModelError::UnusedPoint { point: 6 });
    let mut m = two_quads();
    m.cells.clear();
    assert_eq!(err(m), ModelError::NoCells);
}

/// Two quads whose zones come out of order (cell 0 in zone 1).
fn zones_out_of_order() -> archmesh_writers::Mesh2d {
    let mut m = two_quads();
    m.zones.push(CellZone {
        name: "solid_a".into(),
    });
    m.cell_zone = vec![1, 0];
    m
}

#[test]
fn non_contiguous_zones_are_renumbered() {
    let m = zones_out_of_order();
    let fm = m.validate().expect("valid");
    assert!(fm.is_renumbered());
    assert_eq!(fm.original_cell(0), 1);
    assert_eq!(fm.cell_number(1), 0);
    assert_eq!(fm.zone_cells(0), 0..1);
    assert_eq!(fm.zone_cells(1), 1..2);
    assert_eq!(fm.in_cell_order(&m.cell_fields[0].values), vec![0.5, 1.0]);
    // The shared face is still oriented counter-clockwise around its owner,
    // now the old cell 1 (x in [1,2]): it runs 4→1, downwards at x = 1.
    let f = fm.internal_faces()[0];
    assert_eq!((f.nodes, f.owner, f.neighbour_cell()), ([4, 1], 0, Some(1)));
}

/// The two steps of validate: `check` passes a mesh whose only defects are
/// its edges' and keeps validate's cell numbering; `faces` then finds what
/// validate finds, and on a good mesh the same faces.
#[test]
fn check_then_faces_is_validate() {
    let mut m = two_quads();
    m.boundary.retain(|e| e.nodes != [2, 5]);
    let cells = m.check().expect("no defect but an edge's");
    assert_eq!(cells.faces().expect_err("the edge"), err(m.clone()));

    let mut m = two_quads();
    m.cells[1] = [1, 4, 5, 2];
    assert_eq!(m.check().expect_err("a cell's defect"), err(m.clone()));

    let m = zones_out_of_order();
    let cells = m.check().expect("valid");
    assert!(cells.is_renumbered());
    assert_eq!(cells.original_cell(0), 1);
    let (two_steps, whole) = (cells.faces().expect("valid"), m.validate().expect("valid"));
    assert_eq!(two_steps.faces(), whole.faces());
    assert_eq!(two_steps.n_internal(), whole.n_internal());
    assert_eq!(two_steps.original_cell(0), whole.original_cell(0));
}
