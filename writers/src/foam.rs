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

use crate::facemesh::FaceMesh;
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

/// Total face count of the extruded mesh: 2D faces + front + back.
pub fn n_faces(mesh: &FaceMesh<'_>) -> usize {
    mesh.faces().len() + 2 * mesh.n_cells()
}

fn header<W: Write + ?Sized>(o: &mut Out<'_, W>, class: &str, object: &str, note: Option<&str>) {
    o.str("/*--------------------------------*- C++ -*----------------------------------*\\\n");
    o.str("  Written by archmesh-writers\n");
    o.str("\\*---------------------------------------------------------------------------*/\n");
    o.str("FoamFile\n{\n    version     2.0;\n    format      ascii;\n    class       ");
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

/// `points`: 2N points, the 2D points at z = 0 then at z = `dz` (metres).
pub fn write_points<W: Write + ?Sized>(mesh: &FaceMesh<'_>, dz: f64, w: &mut W) -> io::Result<()> {
    let mut o = Out::new(w);
    header(&mut o, "vectorField", "points", None);
    o.dec(2 * mesh.n_points() as u64);
    o.str("\n(\n");
    for z in [0.0, dz] {
        for p in &mesh.mesh().points {
            o.byte(b'(');
            o.f64(p[0]);
            o.byte(b' ');
            o.f64(p[1]);
            o.byte(b' ');
            if z == 0.0 {
                o.byte(b'0');
            } else {
                o.f64(z);
            }
            o.str(")\n");
            o.maybe_flush()?;
        }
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
    let n = mesh.n_points() as u32;
    let mut o = Out::new(w);
    header(&mut o, "faceList", "faces", None);
    o.dec(n_faces(mesh) as u64);
    o.str("\n(\n");
    for f in mesh.faces() {
        let [a, b] = f.nodes;
        quad(&mut o, [a, b, b + n, a + n]);
        o.maybe_flush()?;
    }
    for c in 0..mesh.n_cells() as u32 {
        let [v0, v1, v2, v3] = mesh.cell(c);
        quad(&mut o, [v0, v3, v2, v1]);
        o.maybe_flush()?;
    }
    for c in 0..mesh.n_cells() as u32 {
        let v = mesh.cell(c);
        quad(&mut o, v.map(|x| x + n));
        o.maybe_flush()?;
    }
    footer(&mut o);
    o.finish()
}

/// `owner`: owner cell of every face (front and back faces: their cell).
pub fn write_owner<W: Write + ?Sized>(mesh: &FaceMesh<'_>, w: &mut W) -> io::Result<()> {
    let mut o = Out::new(w);
    header(&mut o, "labelList", "owner", Some(&size_note(mesh)));
    o.dec(n_faces(mesh) as u64);
    o.str("\n(\n");
    for f in mesh.faces() {
        o.dec(f.owner as u64);
        o.byte(b'\n');
        o.maybe_flush()?;
    }
    for _ in 0..2 {
        for c in 0..mesh.n_cells() as u64 {
            o.dec(c);
            o.byte(b'\n');
            o.maybe_flush()?;
        }
    }
    footer(&mut o);
    o.finish()
}

/// `neighbour`: neighbour cell of every internal face.
pub fn write_neighbour<W: Write + ?Sized>(mesh: &FaceMesh<'_>, w: &mut W) -> io::Result<()> {
    let mut o = Out::new(w);
    header(&mut o, "labelList", "neighbour", Some(&size_note(mesh)));
    o.dec(mesh.n_internal() as u64);
    o.str("\n(\n");
    for f in mesh.internal_faces() {
        // Internal faces always have a neighbour; 0 is unreachable filler.
        o.dec(f.neighbour.unwrap_or(0) as u64);
        o.byte(b'\n');
        o.maybe_flush()?;
    }
    footer(&mut o);
    o.finish()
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
    header(&mut o, "polyBoundaryMesh", "boundary", None);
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

/// Writes polyMesh file `name` (one of [`POLYMESH_FILES`]); `dz` in metres is
/// used only by `points`. Unknown names are an `InvalidInput` error.
pub fn write_polymesh_file<W: Write + ?Sized>(
    mesh: &FaceMesh<'_>,
    name: &str,
    dz: f64,
    w: &mut W,
) -> io::Result<()> {
    match name {
        "points" => write_points(mesh, dz, w),
        "faces" => write_faces(mesh, w),
        "owner" => write_owner(mesh, w),
        "neighbour" => write_neighbour(mesh, w),
        "boundary" => write_boundary(mesh, w),
        _ => Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("unknown polyMesh file {name:?}"),
        )),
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
