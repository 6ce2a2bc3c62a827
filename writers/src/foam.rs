//! OpenFOAM polyMesh of the 2D mesh extruded one cell thick in z.
//!
//! 2D point k becomes points k (z = 0) and k + N (z = dz). A face with nodes
//! a→b (counter-clockwise around its owner) becomes (a b b+N a+N), whose
//! right-hand normal points away from the owner. Each cell adds a back face
//! (v0 v3 v2 v1) at z = 0 and a front face (v0+N v1+N v2+N v3+N) at z = dz;
//! all of them form the last patch, `frontAndBack`, of type `empty`.
//!
//! Face order: internal faces (upper-triangular, as in [`FaceMesh`]), then
//! each patch's faces, then `frontAndBack` (all back faces, then all front
//! faces, by cell). One function per file, each writing to `impl Write`; the
//! caller places them in `constant/polyMesh/`.
//!
//! Two encodings ([`FoamFormat`]): ASCII, and OpenFOAM's binary, in which
//! each list is its length, then `(`, the raw little-endian values (32-bit
//! labels, 64-bit scalars, as the header's `arch` entry says) and `)`. In
//! binary the faces are a `faceCompactList`: the offsets of the faces'
//! first nodes (one more than there are faces), then all nodes. Both
//! encodings list the same values in the same order (the iterators below).

use crate::facemesh::{CellMesh, FaceMesh};
use crate::model::PatchKind;
use crate::numfmt::Out;
use std::io::{self, Write};

/// Name of the empty patch holding the front and back faces.
pub const FRONT_AND_BACK: &str = "frontAndBack";

/// The polyMesh file names, in the order a caller would usually write them.
pub const POLYMESH_FILES: [&str; 5] = ["points", "faces", "owner", "neighbour", "boundary"];

/// OpenFOAM patch type of a patch kind.
pub fn patch_type(kind: PatchKind) -> &'static str {
    match kind {
        PatchKind::Wall => "wall",
        PatchKind::Symmetry => "symmetryPlane",
        PatchKind::VelocityInlet
        | PatchKind::PressureInlet
        | PatchKind::PressureOutlet
        | PatchKind::Outflow
        | PatchKind::PressureFarField => "patch",
    }
}

/// How the polyMesh's `points`, `faces`, `owner` and `neighbour` are
/// encoded; `boundary` is a dictionary and always text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FoamFormat {
    /// Text, one value or tuple a line.
    Ascii,
    /// OpenFOAM's binary lists: a third of the text's size for the faces
    /// and no number formatting. OpenFOAM reads it on any machine of the
    /// same byte order (the header names it). The default.
    #[default]
    Binary,
}

impl FoamFormat {
    fn word(self) -> &'static str {
        match self {
            FoamFormat::Ascii => "ascii",
            FoamFormat::Binary => "binary",
        }
    }
}

/// The binary header's `arch` entry: what the raw values are.
const ARCH: &str = "LSB;label=32;scalar=64";

/// Total face count of the extruded mesh: 2D faces + front + back.
pub fn n_faces(mesh: &FaceMesh<'_>) -> usize {
    mesh.faces().len() + 2 * mesh.n_cells()
}

/// The file's banner and `FoamFile` dictionary; binary files name what
/// their raw values are (`arch`).
fn header<W: Write + ?Sized>(
    o: &mut Out<'_, W>,
    format: FoamFormat,
    class: &str,
    object: &str,
    note: Option<&str>,
) {
    o.str("/*--------------------------------*- C++ -*----------------------------------*\\\n");
    o.str("  Written by archmesh-writers\n");
    o.str("\\*---------------------------------------------------------------------------*/\n");
    o.str("FoamFile\n{\n    version     2.0;\n    format      ");
    o.str(format.word());
    o.str(";\n");
    if format == FoamFormat::Binary {
        o.str("    arch        \"");
        o.str(ARCH);
        o.str("\";\n");
    }
    o.str("    class       ");
    o.str(class);
    o.str(";\n");
    if let Some(note) = note {
        o.str("    note        \"");
        o.str(note);
        o.str("\";\n");
    }
    o.str("    location    \"constant/polyMesh\";\n    object      ");
    o.str(object);
    o.str(
        ";\n}\n// * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * //\n\n",
    );
}

fn size_note(mesh: &FaceMesh<'_>) -> String {
    format!(
        "nPoints:{} nCells:{} nFaces:{} nInternalFaces:{}",
        2 * mesh.n_points(),
        mesh.n_cells(),
        n_faces(mesh),
        mesh.n_internal()
    )
}

fn footer<W: Write + ?Sized>(o: &mut Out<'_, W>) {
    o.str(")\n\n// ************************************************************************* //\n");
}

/// The 3D points: the 2D points at z = 0, then at z = `dz`.
fn points_3d<'m>(mesh: &'m CellMesh<'_>, dz: f64) -> impl Iterator<Item = [f64; 3]> + 'm {
    [0.0, dz]
        .into_iter()
        .flat_map(move |z| mesh.mesh().points.iter().map(move |p| [p[0], p[1], z]))
}

/// The faces' nodes in polyMesh face order: the 2D faces extruded, the back
/// faces, the front faces.
fn face_nodes<'m>(mesh: &'m FaceMesh<'_>) -> impl Iterator<Item = [u32; 4]> + 'm {
    let n = mesh.n_points() as u32;
    let cells = 0..mesh.n_cells() as u32;
    let sides = mesh.faces().iter().map(move |f| {
        let [a, b] = f.nodes;
        [a, b, b + n, a + n]
    });
    let back = cells.clone().map(|c| {
        let [v0, v1, v2, v3] = mesh.cell(c);
        [v0, v3, v2, v1]
    });
    let front = cells.map(move |c| mesh.cell(c).map(|x| x + n));
    sides.chain(back).chain(front)
}

/// The owner cell of every face (front and back faces: their cell).
fn owners<'m>(mesh: &'m FaceMesh<'_>) -> impl Iterator<Item = u32> + 'm {
    let cells = 0..mesh.n_cells() as u32;
    mesh.faces()
        .iter()
        .map(|f| f.owner)
        .chain(cells.clone())
        .chain(cells)
}

/// The neighbour cell of every internal face.
fn neighbours<'m>(mesh: &'m FaceMesh<'_>) -> impl Iterator<Item = u32> + 'm {
    // Internal faces always have a neighbour; 0 is unreachable filler.
    mesh.internal_faces()
        .iter()
        .map(|f| f.neighbour_cell().unwrap_or(0))
}

/// `points`: 2N points, the 2D points at z = 0 then at z = `dz` (metres).
pub fn write_points<W: Write + ?Sized>(mesh: &CellMesh<'_>, dz: f64, w: &mut W) -> io::Result<()> {
    let mut o = Out::new(w);
    header(&mut o, FoamFormat::Ascii, "vectorField", "points", None);
    o.dec(2 * mesh.n_points() as u64);
    o.str("\n(\n");
    for [x, y, z] in points_3d(mesh, dz) {
        o.byte(b'(');
        o.f64(x);
        o.byte(b' ');
        o.f64(y);
        o.byte(b' ');
        if z == 0.0 {
            o.byte(b'0');
        } else {
            o.f64(z);
        }
        o.str(")\n");
        o.maybe_flush()?;
    }
    footer(&mut o);
    o.finish()
}

fn quad<W: Write + ?Sized>(o: &mut Out<'_, W>, v: [u32; 4]) {
    o.str("4(");
    o.dec(v[0] as u64);
    for x in &v[1..] {
        o.byte(b' ');
        o.dec(*x as u64);
    }
    o.str(")\n");
}

/// `faces`: every face as `4(a b c d)`, in polyMesh face order.
pub fn write_faces<W: Write + ?Sized>(mesh: &FaceMesh<'_>, w: &mut W) -> io::Result<()> {
    let mut o = Out::new(w);
    header(&mut o, FoamFormat::Ascii, "faceList", "faces", None);
    o.dec(n_faces(mesh) as u64);
    o.str("\n(\n");
    for f in face_nodes(mesh) {
        quad(&mut o, f);
        o.maybe_flush()?;
    }
    footer(&mut o);
    o.finish()
}

/// A list of labels, one a line.
fn write_labels<W: Write + ?Sized>(
    o: &mut Out<'_, W>,
    len: usize,
    labels: impl Iterator<Item = u32>,
) -> io::Result<()> {
    o.dec(len as u64);
    o.str("\n(\n");
    for l in labels {
        o.dec(l as u64);
        o.byte(b'\n');
        o.maybe_flush()?;
    }
    footer(o);
    Ok(())
}

/// `owner`: owner cell of every face (front and back faces: their cell).
pub fn write_owner<W: Write + ?Sized>(mesh: &FaceMesh<'_>, w: &mut W) -> io::Result<()> {
    let mut o = Out::new(w);
    header(
        &mut o,
        FoamFormat::Ascii,
        "labelList",
        "owner",
        Some(&size_note(mesh)),
    );
    write_labels(&mut o, n_faces(mesh), owners(mesh))?;
    o.finish()
}

/// `neighbour`: neighbour cell of every internal face.
pub fn write_neighbour<W: Write + ?Sized>(mesh: &FaceMesh<'_>, w: &mut W) -> io::Result<()> {
    let mut o = Out::new(w);
    header(
        &mut o,
        FoamFormat::Ascii,
        "labelList",
        "neighbour",
        Some(&size_note(mesh)),
    );
    write_labels(&mut o, mesh.n_internal(), neighbours(mesh))?;
    o.finish()
}

/// The binary encoding: each writer lists the same values as its ASCII
/// twin above, raw.
mod binary {
    use super::*;

    /// A raw list's opening: its length and `(`.
    fn open_list<W: Write + ?Sized>(o: &mut Out<'_, W>, len: usize) {
        o.dec(len as u64);
        o.str("\n(");
    }

    fn labels<W: Write + ?Sized>(
        o: &mut Out<'_, W>,
        values: impl Iterator<Item = u32>,
    ) -> io::Result<()> {
        // `validate` keeps every label, face-node offsets included, below 2³¹.
        for v in values {
            o.bytes(&(v as i32).to_le_bytes());
            o.maybe_flush()?;
        }
        Ok(())
    }

    pub(super) fn points<W: Write + ?Sized>(
        mesh: &CellMesh<'_>,
        dz: f64,
        w: &mut W,
    ) -> io::Result<()> {
        let mut o = Out::new(w);
        header(&mut o, FoamFormat::Binary, "vectorField", "points", None);
        open_list(&mut o, 2 * mesh.n_points());
        for p in points_3d(mesh, dz) {
            for x in p {
                o.bytes(&x.to_le_bytes());
            }
            o.maybe_flush()?;
        }
        footer(&mut o);
        o.finish()
    }

    pub(super) fn faces<W: Write + ?Sized>(mesh: &FaceMesh<'_>, w: &mut W) -> io::Result<()> {
        let n = n_faces(mesh);
        let mut o = Out::new(w);
        header(&mut o, FoamFormat::Binary, "faceCompactList", "faces", None);
        open_list(&mut o, n + 1);
        labels(&mut o, (0..=n as u32).map(|f| 4 * f))?;
        o.str(")\n\n");
        open_list(&mut o, 4 * n);
        labels(&mut o, face_nodes(mesh).flatten())?;
        footer(&mut o);
        o.finish()
    }

    fn label_file<W: Write + ?Sized>(
        mesh: &FaceMesh<'_>,
        object: &str,
        len: usize,
        values: impl Iterator<Item = u32>,
        w: &mut W,
    ) -> io::Result<()> {
        let note = size_note(mesh);
        let mut o = Out::new(w);
        header(&mut o, FoamFormat::Binary, "labelList", object, Some(&note));
        open_list(&mut o, len);
        labels(&mut o, values)?;
        footer(&mut o);
        o.finish()
    }

    pub(super) fn owner<W: Write + ?Sized>(mesh: &FaceMesh<'_>, w: &mut W) -> io::Result<()> {
        label_file(mesh, "owner", n_faces(mesh), owners(mesh), w)
    }

    pub(super) fn neighbour<W: Write + ?Sized>(mesh: &FaceMesh<'_>, w: &mut W) -> io::Result<()> {
        label_file(mesh, "neighbour", mesh.n_internal(), neighbours(mesh), w)
    }
}

fn patch_entry<W: Write + ?Sized>(
    o: &mut Out<'_, W>,
    name: &str,
    ty: &str,
    n: usize,
    start: usize,
) {
    o.str("    ");
    o.str(name);
    o.str("\n    {\n        type            ");
    o.str(ty);
    o.str(";\n");
    // Constraint and wall types belong to the group of their type name.
    if ty != "patch" {
        o.str("        inGroups        List<word> 1(");
        o.str(ty);
        o.str(");\n");
    }
    o.str("        nFaces          ");
    o.dec(n as u64);
    o.str(";\n        startFace       ");
    o.dec(start as u64);
    o.str(";\n    }\n");
}

/// `boundary`: one entry per patch (empty patches included, nFaces 0), then
/// `frontAndBack`.
pub fn write_boundary<W: Write + ?Sized>(mesh: &FaceMesh<'_>, w: &mut W) -> io::Result<()> {
    let mut o = Out::new(w);
    header(
        &mut o,
        FoamFormat::Ascii,
        "polyBoundaryMesh",
        "boundary",
        None,
    );
    o.dec(mesh.patches().len() as u64 + 1);
    o.str("\n(\n");
    for (p, patch) in mesh.patches().iter().enumerate() {
        let r = mesh.patch_range(p);
        patch_entry(
            &mut o,
            &patch.name,
            patch_type(patch.kind),
            r.len(),
            r.start,
        );
    }
    let start = mesh.faces().len();
    patch_entry(&mut o, FRONT_AND_BACK, "empty", 2 * mesh.n_cells(), start);
    footer(&mut o);
    o.finish()
}

/// Writes polyMesh file `name` (one of [`POLYMESH_FILES`]) as ASCII; `dz`
/// in metres is used only by `points`. Unknown names are an `InvalidInput`
/// error.
pub fn write_polymesh_file<W: Write + ?Sized>(
    mesh: &FaceMesh<'_>,
    name: &str,
    dz: f64,
    w: &mut W,
) -> io::Result<()> {
    write_polymesh_file_as(mesh, name, dz, FoamFormat::Ascii, w)
}

/// [`write_polymesh_file`] in either encoding (`boundary` is text in both).
pub fn write_polymesh_file_as<W: Write + ?Sized>(
    mesh: &FaceMesh<'_>,
    name: &str,
    dz: f64,
    format: FoamFormat,
    w: &mut W,
) -> io::Result<()> {
    use FoamFormat::{Ascii, Binary};
    match (name, format) {
        ("points", _) => write_points_as(mesh, dz, format, w),
        ("faces", Ascii) => write_faces(mesh, w),
        ("faces", Binary) => binary::faces(mesh, w),
        ("owner", Ascii) => write_owner(mesh, w),
        ("owner", Binary) => binary::owner(mesh, w),
        ("neighbour", Ascii) => write_neighbour(mesh, w),
        ("neighbour", Binary) => binary::neighbour(mesh, w),
        ("boundary", _) => write_boundary(mesh, w),
        _ => Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("unknown polyMesh file {name:?}"),
        )),
    }
}

/// The `points` file in `format`: the one polyMesh file that needs no
/// faces, so it takes the [`CellMesh`].
pub fn write_points_as<W: Write + ?Sized>(
    mesh: &CellMesh<'_>,
    dz: f64,
    format: FoamFormat,
    w: &mut W,
) -> io::Result<()> {
    match format {
        FoamFormat::Ascii => write_points(mesh, dz, w),
        FoamFormat::Binary => binary::points(mesh, dz, w),
    }
}

/// Minimal `system/` dictionaries so `checkMesh -case DIR` (and a solver
/// set-up step) can run: `(relative path, contents)`.
pub fn system_files() -> Vec<(&'static str, String)> {
    let head = |class: &str, object: &str| {
        format!(
            "FoamFile\n{{\n    version     2.0;\n    format      ascii;\n    class       {class};\n    location    \"system\";\n    object      {object};\n}}\n\n"
        )
    };
    let control = "application     simpleFoam;\nstartFrom       startTime;\nstartTime       0;\nstopAt          endTime;\nendTime         1;\ndeltaT          1;\nwriteControl    timeStep;\nwriteInterval   1;\nwriteFormat     ascii;\nwritePrecision  12;\nwriteCompression off;\ntimeFormat      general;\ntimePrecision   6;\nrunTimeModifiable true;\n";
    let schemes = "ddtSchemes { default steadyState; }\ngradSchemes { default Gauss linear; }\ndivSchemes { default none; }\nlaplacianSchemes { default Gauss linear corrected; }\ninterpolationSchemes { default linear; }\nsnGradSchemes { default corrected; }\nwallDist { method meshWave; }\n";
    let solution = "solvers {}\nSIMPLE { nNonOrthogonalCorrectors 0; }\n";
    vec![
        (
            "system/controlDict",
            head("dictionary", "controlDict") + control,
        ),
        (
            "system/fvSchemes",
            head("dictionary", "fvSchemes") + schemes,
        ),
        (
            "system/fvSolution",
            head("dictionary", "fvSolution") + solution,
        ),
    ]
}
