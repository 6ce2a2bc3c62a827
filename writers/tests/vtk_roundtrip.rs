//! The VTK files parse back (with vtkio) to the right cells and arrays.
mod common;

use archmesh_writers::vtk;
use vtkio::model::{Attribute, CellType, DataSet, Piece, VertexNumbers, Vtk};

fn piece(v: Vtk) -> vtkio::model::UnstructuredGridPiece {
    match v.data {
        DataSet::UnstructuredGrid { pieces, .. } => match pieces.into_iter().next() {
            Some(Piece::Inline(p)) => *p,
            _ => panic!("expected one inline piece"),
        },
        _ => panic!("expected an unstructured grid"),
    }
}

fn names(p: &vtkio::model::UnstructuredGridPiece) -> Vec<String> {
    p.data
        .cell
        .iter()
        .map(|a| match a {
            Attribute::DataArray(d) => d.name.clone(),
            Attribute::Field { name, .. } => name.clone(),
        })
        .collect()
}

#[test]
fn vtu_and_legacy_parse_back() {
    let m = common::jittered_grid();
    let fm = m.validate().expect("valid");
    let mut xml = Vec::new();
    vtk::write_vtu(&fm, &mut xml).expect("vtu");
    let p = piece(Vtk::parse_xml(xml.as_slice()).expect("parse vtu"));
    assert_eq!(p.cells.types.len(), m.cells.len());
    assert!(p.cells.types.iter().all(|t| *t == CellType::Quad));
    assert_eq!(names(&p), vec!["cell_id_half", "zone"]);
    if let VertexNumbers::XML { connectivity, .. } = &p.cells.cell_verts {
        assert_eq!(connectivity[..4], fm.cell(0).map(u64::from));
    }

    let mut legacy = Vec::new();
    vtk::write_legacy_vtk(&fm, &mut legacy).expect("vtk");
    let p = piece(Vtk::parse_legacy_be(legacy.as_slice()).expect("parse legacy"));
    assert_eq!(p.cells.types.len(), m.cells.len());

    let mut bnd = Vec::new();
    vtk::write_boundary_vtu(&fm, &mut bnd).expect("boundary");
    let p = piece(Vtk::parse_xml(bnd.as_slice()).expect("parse boundary"));
    assert_eq!(p.cells.types.len(), m.boundary.len());
    assert!(p.cells.types.iter().all(|t| *t == CellType::Line));
    assert_eq!(names(&p), vec!["patch"]);
    // Only the boundary's own points, and each line still joins the
    // coordinates of its face's two nodes.
    let pts: Vec<f64> = p.points.cast_into().expect("f64 points");
    let mut used: Vec<u32> = fm.boundary_faces().iter().flat_map(|f| f.nodes).collect();
    used.sort_unstable();
    used.dedup();
    assert_eq!(pts.len(), 3 * used.len());
    assert!(used.len() < m.points.len(), "the grid has interior points");
    let VertexNumbers::XML { connectivity, .. } = &p.cells.cell_verts else {
        panic!("XML connectivity expected");
    };
    for (face, line) in fm.boundary_faces().iter().zip(connectivity.chunks_exact(2)) {
        for (&node, &id) in face.nodes.iter().zip(line) {
            let at = &pts[3 * id as usize..3 * id as usize + 3];
            assert_eq!(
                at,
                [m.points[node as usize][0], m.points[node as usize][1], 0.0]
            );
        }
    }
}

/// The values of the named cell array of a parsed piece, as f64.
fn cell_array(p: &vtkio::model::UnstructuredGridPiece, name: &str) -> Vec<f64> {
    p.data
        .cell
        .iter()
        .find_map(|a| match a {
            Attribute::DataArray(d) if d.name == name => d.data.clone().cast_into::<f64>(),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no cell array {name}"))
}

/// Extra arrays go in after the model's fields, value k on written cell
/// k, in both VTK files; arrays of the wrong length or of a name the file
/// already has are refused before a byte is written.
#[test]
fn extra_cell_arrays_are_written_in_cell_order() {
    let m = common::jittered_grid();
    let fm = m.validate().expect("valid");
    assert!(fm.is_renumbered(), "written order differs from the model's");
    let ramp: Vec<f64> = (0..fm.n_cells()).map(|k| k as f64 * 0.5).collect();
    let extra = [vtk::CellArray {
        name: "ramp",
        values: &ramp,
    }];
    let mut xml = Vec::new();
    vtk::write_vtu_with(&fm, &extra, &mut xml).expect("vtu");
    let p = piece(Vtk::parse_xml(xml.as_slice()).expect("parse vtu"));
    assert_eq!(names(&p), vec!["cell_id_half", "ramp", "zone"]);
    assert_eq!(cell_array(&p, "ramp"), ramp);
    let mut legacy = Vec::new();
    vtk::write_legacy_vtk_with(&fm, &extra, &mut legacy).expect("vtk");
    let p = piece(Vtk::parse_legacy_be(legacy.as_slice()).expect("parse legacy"));
    assert_eq!(cell_array(&p, "ramp"), ramp);

    let short = [vtk::CellArray {
        name: "short",
        values: &ramp[1..],
    }];
    let taken = [vtk::CellArray {
        name: "zone",
        values: &ramp,
    }];
    for bad in [&short[..], &taken[..]] {
        let mut out = Vec::new();
        let err = vtk::write_vtu_with(&fm, bad, &mut out).expect_err("refused");
        assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
        assert!(err.to_string().contains(bad[0].name), "{err}");
        assert!(out.is_empty(), "nothing written");
        let err = vtk::write_legacy_vtk_with(&fm, bad, &mut out).expect_err("refused");
        assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
    }
}
