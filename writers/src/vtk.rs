//! VTK output through the `vtkio` crate: the cells as an XML UnstructuredGrid
//! (`mesh.vtu`) or legacy binary `.vtk`, and the boundary faces as line cells
//! (`boundary.vtu`).
//!
//! Points are 3D with z = 0 (metres). `mesh` carries every `cell_fields`
//! array as Float64 cell data plus an Int32 `zone` array; `boundary` carries
//! an Int32 `patch` array (index into `Mesh2d::patches`). Cells are in
//! [`FaceMesh`] writer numbering, like the other formats.

use crate::facemesh::FaceMesh;
use std::io::{self, Write};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, UnstructuredGridPiece, Version,
    VertexNumbers, Vtk,
};

/// Name of the Int32 zone-index cell array.
pub const ZONE_ARRAY: &str = "zone";
/// Name of the Int32 patch-index cell array of the boundary file.
pub const PATCH_ARRAY: &str = "patch";

fn points_3d(mesh: &FaceMesh<'_>) -> Vec<f64> {
    let mut v = Vec::with_capacity(3 * mesh.n_points());
    for p in &mesh.mesh().points {
        v.extend_from_slice(&[p[0], p[1], 0.0]);
    }
    v
}

/// Cell connectivity in the layout the chosen flavour expects.
fn vertex_numbers(conn: Vec<u64>, per_cell: usize, legacy: bool) -> VertexNumbers {
    let n_cells = conn.len() / per_cell;
    if legacy {
        let mut vertices = Vec::with_capacity(n_cells * (per_cell + 1));
        for c in conn.chunks_exact(per_cell) {
            vertices.push(per_cell as u32);
            // Point ids fit in u32: validate caps them below i32::MAX.
            vertices.extend(c.iter().map(|&x| x as u32));
        }
        VertexNumbers::Legacy {
            num_cells: n_cells as u32,
            vertices,
        }
    } else {
        let offsets = (1..=n_cells as u64).map(|i| i * per_cell as u64).collect();
        VertexNumbers::XML {
            connectivity: conn,
            offsets,
        }
    }
}

fn cell_data(mesh: &FaceMesh<'_>) -> Attributes {
    let mut cell = Vec::with_capacity(mesh.mesh().cell_fields.len() + 1);
    for f in &mesh.mesh().cell_fields {
        cell.push(Attribute::scalars(f.name.as_str(), 1).with_data(mesh.in_cell_order(&f.values)));
    }
    let zone: Vec<i32> = mesh
        .in_cell_order(&mesh.mesh().cell_zone)
        .into_iter()
        .map(|z| z as i32)
        .collect();
    cell.push(Attribute::scalars(ZONE_ARRAY, 1).with_data(zone));
    Attributes {
        point: Vec::new(),
        cell,
    }
}

fn mesh_piece(mesh: &FaceMesh<'_>, legacy: bool) -> UnstructuredGridPiece {
    let mut conn = Vec::with_capacity(4 * mesh.n_cells());
    for c in 0..mesh.n_cells() as u32 {
        conn.extend(mesh.cell(c).iter().map(|&v| v as u64));
    }
    UnstructuredGridPiece {
        points: points_3d(mesh).into(),
        cells: Cells {
            cell_verts: vertex_numbers(conn, 4, legacy),
            types: vec![CellType::Quad; mesh.n_cells()],
        },
        data: cell_data(mesh),
    }
}

fn boundary_piece(mesh: &FaceMesh<'_>) -> UnstructuredGridPiece {
    let faces = mesh.boundary_faces();
    let conn = faces
        .iter()
        .flat_map(|f| f.nodes.map(|v| v as u64))
        .collect();
    let mut patch = Vec::with_capacity(faces.len());
    for p in 0..mesh.patches().len() {
        patch.resize(patch.len() + mesh.patch_range(p).len(), p as i32);
    }
    UnstructuredGridPiece {
        points: points_3d(mesh).into(),
        cells: Cells {
            cell_verts: vertex_numbers(conn, 2, false),
            types: vec![CellType::Line; faces.len()],
        },
        data: Attributes {
            point: Vec::new(),
            cell: vec![Attribute::scalars(PATCH_ARRAY, 1).with_data(patch)],
        },
    }
}

fn vtk_file(piece: UnstructuredGridPiece, title: &str, version: Version) -> Vtk {
    // vtkio writes binary data in the byte order given here. Legacy binary
    // files must be big-endian (VTK's legacy reader assumes it, and crashed
    // on a little-endian file in testing); XML files declare their order.
    let byte_order = match version {
        Version::Legacy { .. } => ByteOrder::BigEndian,
        _ => ByteOrder::LittleEndian,
    };
    Vtk {
        version,
        title: title.to_string(),
        byte_order,
        data: DataSet::inline(piece),
        file_path: None,
    }
}

fn to_io(e: vtkio::Error) -> io::Error {
    io::Error::other(format!("vtkio: {e}"))
}

/// Writes the quads as an XML UnstructuredGrid (`.vtu`, base64 binary,
/// uncompressed). Pass a buffered writer for large meshes.
pub fn write_vtu<W: Write>(mesh: &FaceMesh<'_>, w: W) -> io::Result<()> {
    vtk_file(mesh_piece(mesh, false), "archmesh", Version::new_xml(1, 0))
        .write_xml(w)
        .map_err(to_io)
}

/// Writes the quads as a legacy binary `.vtk` file (big-endian, as the legacy
/// format requires). Pass a buffered writer for large meshes.
pub fn write_legacy_vtk<W: Write>(mesh: &FaceMesh<'_>, w: W) -> io::Result<()> {
    vtk_file(
        mesh_piece(mesh, true),
        "archmesh",
        Version::new_legacy(4, 2),
    )
    .write_legacy(w)
    .map_err(to_io)
}

/// Writes the boundary faces as VTK_LINE cells with an Int32 `patch` array,
/// in [`FaceMesh`] face order. Pass a buffered writer for large meshes.
pub fn write_boundary_vtu<W: Write>(mesh: &FaceMesh<'_>, w: W) -> io::Result<()> {
    vtk_file(
        boundary_piece(mesh),
        "archmesh boundary",
        Version::new_xml(1, 0),
    )
    .write_xml(w)
    .map_err(to_io)
}
