//! VTK output: the cells as an XML UnstructuredGrid (`mesh.vtu`, streamed
//! here: vtkio builds the whole document in memory, about three times the
//! file, which broke the memory budget at millions of cells) or legacy binary
//! `.vtk` (through the `vtkio` crate), and the boundary faces as line cells
//! (`boundary.vtu`, streamed). The tests read the streamed files back with
//! vtkio's parser and with VTK.
//!
//! Points are 3D with z = 0 (metres). `mesh` carries every `cell_fields`
//! array as Float32 cell data, then any [`CellArray`]s the caller adds
//! (`write_vtu_with`, Float64), then an Int32 `zone` array; `boundary` carries
//! an Int32 `patch` array (index into `Mesh2d::patches`). Cells are in
//! [`FaceMesh`] writer numbering, like the other formats.

use crate::facemesh::{CellMesh, FaceMesh};
use std::io::{self, Write};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, UnstructuredGridPiece, Version,
    VertexNumbers, Vtk,
};

/// Name of the Int32 zone-index cell array.
pub const ZONE_ARRAY: &str = "zone";
/// Name of the Int32 patch-index cell array of the boundary file.
pub const PATCH_ARRAY: &str = "patch";

fn points_3d(mesh: &CellMesh<'_>) -> Vec<f64> {
    let mut v = Vec::with_capacity(3 * mesh.n_points());
    for p in &mesh.mesh().points {
        v.extend_from_slice(&[p[0], p[1], 0.0]);
    }
    v
}

/// Legacy cell connectivity: per cell its vertex count, then its vertices.
fn legacy_vertices(conn: &[u32], per_cell: usize) -> VertexNumbers {
    let n_cells = conn.len() / per_cell;
    let mut vertices = Vec::with_capacity(n_cells * (per_cell + 1));
    for c in conn.chunks_exact(per_cell) {
        vertices.push(per_cell as u32);
        vertices.extend_from_slice(c);
    }
    VertexNumbers::Legacy {
        num_cells: n_cells as u32,
        vertices,
    }
}

fn cell_data(mesh: &CellMesh<'_>, extra: &[CellArray<'_>]) -> Attributes {
    let mut cell = Vec::with_capacity(mesh.mesh().cell_fields.len() + extra.len() + 1);
    for f in &mesh.mesh().cell_fields {
        cell.push(Attribute::scalars(f.name.as_str(), 1).with_data(mesh.in_cell_order(&f.values)));
    }
    for a in extra {
        cell.push(Attribute::scalars(a.name, 1).with_data(a.values.to_vec()));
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

fn legacy_piece(mesh: &CellMesh<'_>, extra: &[CellArray<'_>]) -> UnstructuredGridPiece {
    // Point ids fit in u32: validate caps them below i32::MAX.
    let conn: Vec<u32> = (0..mesh.n_cells() as u32)
        .flat_map(|c| mesh.cell(c))
        .collect();
    UnstructuredGridPiece {
        points: points_3d(mesh).into(),
        cells: Cells {
            cell_verts: legacy_vertices(&conn, 4),
            types: vec![CellType::Quad; mesh.n_cells()],
        },
        data: cell_data(mesh, extra),
    }
}

fn to_io(e: vtkio::Error) -> io::Error {
    io::Error::other(format!("vtkio: {e}"))
}

/// A Float64 cell array written beside the model's `cell_fields`, its
/// values in the written cell order (that of [`FaceMesh`] and of every
/// format), not the model's: figures taken on the face list, such as a
/// solver's checks, come numbered so.
#[derive(Debug, Clone, Copy)]
pub struct CellArray<'a> {
    pub name: &'a str,
    pub values: &'a [f64],
}

/// Refuses extra arrays of the wrong length or whose names the file
/// already uses (two arrays of one name: readers keep one).
fn check_extra(mesh: &CellMesh<'_>, extra: &[CellArray<'_>]) -> io::Result<()> {
    let taken = |name: &str, upto: usize| {
        name == ZONE_ARRAY
            || mesh.mesh().cell_fields.iter().any(|f| f.name == name)
            || extra[..upto].iter().any(|a| a.name == name)
    };
    for (i, a) in extra.iter().enumerate() {
        if a.values.len() != mesh.n_cells() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "cell array `{}` has {} values for {} cells",
                    a.name,
                    a.values.len(),
                    mesh.n_cells()
                ),
            ));
        }
        if taken(a.name, i) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "cell array `{}`: the file already has an array of that name",
                    a.name
                ),
            ));
        }
    }
    Ok(())
}

/// Writes the quads as an XML UnstructuredGrid (`.vtu`, base64 binary,
/// uncompressed, UInt64 headers). Streamed: each array is encoded as it is
/// written, so memory does not grow with the file. Pass a buffered writer.
pub fn write_vtu<W: Write>(mesh: &CellMesh<'_>, w: W) -> io::Result<()> {
    write_vtu_with(mesh, &[], w)
}

/// [`write_vtu`] with `extra` cell arrays after the model's fields.
pub fn write_vtu_with<W: Write>(
    mesh: &CellMesh<'_>,
    extra: &[CellArray<'_>],
    w: W,
) -> io::Result<()> {
    check_extra(mesh, extra)?;
    let n = mesh.n_cells();
    let fields = &mesh.mesh().cell_fields;
    let mut x = XmlOut::begin(
        w,
        mesh.n_points(),
        n,
        fields.first().map_or(ZONE_ARRAY, |f| f.name.as_str()),
    )?;
    for f in fields {
        x.array(
            "Float32",
            &f.name,
            1,
            n,
            (0..n as u32).map(|c| f.values[mesh.original_cell(c) as usize]),
        )?;
    }
    for a in extra {
        x.array("Float64", a.name, 1, n, a.values.iter().copied())?;
    }
    x.array(
        "Int32",
        ZONE_ARRAY,
        1,
        n,
        (0..n as u32).map(|c| mesh.cell_zone(c) as i32),
    )?;
    let pts = &mesh.mesh().points;
    x.points(pts.len(), pts.iter().copied())?;
    let conn = (0..n as u32).flat_map(|c| mesh.cell(c)).map(|v| v as i32);
    x.cells(conn, 4, n, 9)?;
    x.end()
}

/// Writes the boundary faces as VTK_LINE cells with an Int32 `patch` array,
/// in [`FaceMesh`] face order. Only the points the faces use are written
/// (ascending in mesh numbering): the boundary of a large mesh touches a
/// few per cent of its points, and the full array made this file half the
/// size of `mesh.vtu`. Streamed like [`write_vtu`].
pub fn write_boundary_vtu<W: Write>(mesh: &FaceMesh<'_>, w: W) -> io::Result<()> {
    let faces = mesh.boundary_faces();
    let mut used: Vec<u32> = faces.iter().flat_map(|f| f.nodes).collect();
    used.sort_unstable();
    used.dedup();
    let mut x = XmlOut::begin(w, used.len(), faces.len(), PATCH_ARRAY)?;
    let patch = (0..mesh.patches().len())
        .flat_map(|p| std::iter::repeat_n(p as i32, mesh.patch_range(p).len()));
    x.array("Int32", PATCH_ARRAY, 1, faces.len(), patch)?;
    let pts = &mesh.mesh().points;
    x.points(used.len(), used.iter().map(|&v| pts[v as usize]))?;
    // Every node is in `used`, so the search always finds it.
    let local = |v: u32| used.binary_search(&v).unwrap_or_default() as i32;
    let conn = faces.iter().flat_map(|f| f.nodes).map(local);
    x.cells(conn, 2, faces.len(), 3)?;
    x.end()
}

/// Little-endian bytes of a value written into a binary DataArray.
trait LeBytes: Copy {
    const SIZE: usize;
    fn put(self, out: &mut Vec<u8>);
}

macro_rules! le_bytes {
    ($($t:ty),*) => {$(
        impl LeBytes for $t {
            const SIZE: usize = std::mem::size_of::<$t>();
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    )*};
}
le_bytes!(f64, f32, i32, u64, u8);

/// The XML skeleton of one UnstructuredGrid piece, with its arrays streamed.
struct XmlOut<W: Write> {
    w: W,
}

impl<W: Write> XmlOut<W> {
    fn begin(mut w: W, points: usize, cells: usize, first_scalar: &str) -> io::Result<Self> {
        write!(
            w,
            r#"<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64">
<UnstructuredGrid>
<Piece NumberOfPoints="{points}" NumberOfCells="{cells}">
<CellData Scalars="{}">
"#,
            xml_escape(first_scalar)
        )?;
        Ok(XmlOut { w })
    }

    /// One binary DataArray of `count` values: base64 of the UInt64 byte
    /// count followed by the values, encoded as one stream (as VTK writes it).
    fn array<T: LeBytes>(
        &mut self,
        kind: &str,
        name: &str,
        components: usize,
        count: usize,
        values: impl Iterator<Item = T>,
    ) -> io::Result<()> {
        write!(
            self.w,
            r#"<DataArray type="{kind}" Name="{}" NumberOfComponents="{components}" format="binary">"#,
            xml_escape(name)
        )?;
        {
            let mut enc = base64::write::EncoderWriter::new(
                &mut self.w,
                &base64::engine::general_purpose::STANDARD,
            );
            enc.write_all(&((count * T::SIZE) as u64).to_le_bytes())?;
            let mut chunk = Vec::with_capacity(CHUNK_BYTES + 8);
            for v in values {
                v.put(&mut chunk);
                if chunk.len() >= CHUNK_BYTES {
                    enc.write_all(&chunk)?;
                    chunk.clear();
                }
            }
            enc.write_all(&chunk)?;
            enc.finish()?;
        }
        self.w.write_all(b"</DataArray>\n")
    }

    /// The `count` points as 3D with z = 0.
    fn points(&mut self, count: usize, pts: impl Iterator<Item = [f64; 2]>) -> io::Result<()> {
        self.w.write_all(b"</CellData>\n<Points>\n")?;
        let xyz = pts.flat_map(|p| [p[0], p[1], 0.0]);
        self.array("Float64", "Points", 3, 3 * count, xyz)?;
        self.w.write_all(b"</Points>\n<Cells>\n")
    }

    fn cells(
        &mut self,
        conn: impl Iterator<Item = i32>,
        per_cell: usize,
        n: usize,
        vtk_type: u8,
    ) -> io::Result<()> {
        // Int32 ids and offsets: validate keeps points below i32::MAX / 2 and
        // cells below i32::MAX / 24, so both fit, and the file is 26 bytes a
        // quad smaller than with UInt64.
        self.array("Int32", "connectivity", 1, per_cell * n, conn)?;
        self.array(
            "Int32",
            "offsets",
            1,
            n,
            (1..=n).map(|i| (i * per_cell) as i32),
        )?;
        self.array("UInt8", "types", 1, n, std::iter::repeat_n(vtk_type, n))?;
        self.w.write_all(b"</Cells>\n")
    }

    fn end(mut self) -> io::Result<()> {
        self.w
            .write_all(b"</Piece>\n</UnstructuredGrid>\n</VTKFile>\n")?;
        self.w.flush()
    }
}

/// Bytes handed to the base64 encoder at a time.
const CHUNK_BYTES: usize = 1 << 16;

/// Names come from the caller; quotes and markup characters are escaped.
fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Writes the quads as a legacy binary `.vtk` file (big-endian, as the legacy
/// format requires: VTK's legacy reader assumes it, and crashed on a
/// little-endian file in testing). Pass a buffered writer for large meshes.
pub fn write_legacy_vtk<W: Write>(mesh: &CellMesh<'_>, w: W) -> io::Result<()> {
    write_legacy_vtk_with(mesh, &[], w)
}

/// [`write_legacy_vtk`] with `extra` cell arrays after the model's fields.
pub fn write_legacy_vtk_with<W: Write>(
    mesh: &CellMesh<'_>,
    extra: &[CellArray<'_>],
    w: W,
) -> io::Result<()> {
    check_extra(mesh, extra)?;
    Vtk {
        version: Version::new_legacy(4, 2),
        title: "archmesh".to_string(),
        byte_order: ByteOrder::BigEndian,
        data: DataSet::inline(legacy_piece(mesh, extra)),
        file_path: None,
    }
    .write_legacy(w)
    .map_err(to_io)
}
