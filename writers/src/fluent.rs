//! Fluent 2D mesh (`.msh`), ASCII or binary.
//!
//! Layout (see the reference notes): comment, dimension `(2 2)`, the three
//! declaration sections, one node zone, one cell zone per non-empty
//! [`CellZone`](crate::CellZone), one interior face zone and one face zone per
//! non-empty patch, then the `(45 ...)` zone-name sections. Every integer in
//! the 10/12/13 headers and bodies is hexadecimal; section numbers and the
//! zone ids in the 45 sections are decimal. Ids are 1-based. For a face
//! `n0 n1 c0 c1`, `c0` lies on the left of n0→n1 and `c1 = 0` on the boundary.
//!
//! Binary files keep the ASCII headers but store nodes as section 3010
//! (little-endian f64) and faces as section 2013 (little-endian i32), each as
//! `(3010 (header)\n(` + raw data + `)\nEnd of Binary Section   3010)\n`.
//! VTK and meshio read them; OpenFOAM's `fluentMeshToFoam` does not.

use crate::facemesh::{Face, FaceMesh};
use crate::model::PatchKind;
use crate::numfmt::Out;
use std::io::{self, Write};

/// Node zone id; cell zones follow from 2, then face zones.
const NODE_ZONE: u64 = 1;
/// Cell type 1 (fluid), element type 3 (quadrilateral).
const FLUID_QUAD: &str = " 1 3))\n";
/// BC code of the interior face zone.
const BC_INTERIOR: u64 = 2;

/// Number storage of the node and face sections.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FluentEncoding {
    /// Plain text (readable by Fluent, VTK, meshio and `fluentMeshToFoam`).
    #[default]
    Ascii,
    /// Sections 3010 / 2013 (Fluent, VTK, meshio; not `fluentMeshToFoam`).
    Binary,
}

/// Options of [`write_fluent`].
#[derive(Debug, Clone, Default)]
pub struct FluentOptions {
    pub encoding: FluentEncoding,
    /// Text of the leading `(0 "...")` comment; `"` and control characters
    /// (line breaks, NUL) are replaced, since the section cannot escape them.
    pub comment: String,
}

/// Fluent BC code (decimal value; written in hex) of a patch kind.
pub fn bc_code(kind: PatchKind) -> u64 {
    match kind {
        PatchKind::Wall => 3,
        PatchKind::PressureInlet => 4,
        PatchKind::PressureOutlet => 5,
        PatchKind::Symmetry => 7,
        PatchKind::PressureFarField => 9,
        PatchKind::VelocityInlet => 10,
        PatchKind::Outflow => 36,
    }
}

/// Zone type word used in the `(45 ...)` section.
pub fn zone_type_name(kind: PatchKind) -> &'static str {
    match kind {
        PatchKind::Wall => "wall",
        PatchKind::PressureInlet => "pressure-inlet",
        PatchKind::PressureOutlet => "pressure-outlet",
        PatchKind::Symmetry => "symmetry",
        PatchKind::PressureFarField => "pressure-far-field",
        PatchKind::VelocityInlet => "velocity-inlet",
        PatchKind::Outflow => "outflow",
    }
}

/// One `(45 (id type name)())` entry, collected while writing zones.
struct ZoneName {
    id: u64,
    kind: &'static str,
    name: String,
}

/// Writes the mesh as a 2D Fluent `.msh` file. Coordinates are written as
/// given (metres). Output is buffered internally.
pub fn write_fluent<W: Write + ?Sized>(
    mesh: &FaceMesh<'_>,
    opts: &FluentOptions,
    w: &mut W,
) -> io::Result<()> {
    let mut o = Out::new(w);
    let binary = opts.encoding == FluentEncoding::Binary;
    write_preamble(mesh, &opts.comment, &mut o);
    write_nodes(mesh, binary, &mut o)?;
    let mut names = write_cell_zones(mesh, &mut o);
    let mut next_id = names.last().map_or(NODE_ZONE, |z| z.id) + 1;
    let interior = mesh.internal_faces();
    if !interior.is_empty() {
        write_face_zone(next_id, 1, BC_INTERIOR, interior, binary, &mut o)?;
        names.push(ZoneName {
            id: next_id,
            kind: "interior",
            name: "default-interior".into(),
        });
        next_id += 1;
    }
    for (p, patch) in mesh.patches().iter().enumerate() {
        let range = mesh.patch_range(p);
        if range.is_empty() {
            continue;
        }
        let bc = bc_code(patch.kind);
        let first = range.start as u64 + 1;
        write_face_zone(next_id, first, bc, &mesh.faces()[range], binary, &mut o)?;
        names.push(ZoneName {
            id: next_id,
            kind: zone_type_name(patch.kind),
            name: patch.name.clone(),
        });
        next_id += 1;
    }
    for z in &names {
        o.str("(45 (");
        o.dec(z.id);
        o.byte(b' ');
        o.str(z.kind);
        o.byte(b' ');
        o.str(&z.name);
        o.str(")())\n");
    }
    o.finish()
}

fn write_preamble<W: Write + ?Sized>(mesh: &FaceMesh<'_>, comment: &str, o: &mut Out<'_, W>) {
    let clean: String = comment
        .chars()
        .map(|c| match c {
            '"' => '\'',
            // Line breaks, NUL and the other control characters: a reader
            // scanning the comment for its closing quote need not expect
            // them.
            c if c.is_control() => ' ',
            c => c,
        })
        .collect();
    o.str("(0 \"");
    o.str(&clean);
    o.str("\")\n(2 2)\n(10 (0 1 ");
    o.hex(mesh.n_points() as u64);
    o.str(" 0 2))\n(13 (0 1 ");
    o.hex(mesh.faces().len() as u64);
    o.str(" 0))\n(12 (0 1 ");
    o.hex(mesh.n_cells() as u64);
    o.str(" 0))\n");
}

fn write_nodes<W: Write + ?Sized>(
    mesh: &FaceMesh<'_>,
    binary: bool,
    o: &mut Out<'_, W>,
) -> io::Result<()> {
    let pts = &mesh.mesh().points;
    o.str(if binary { "(3010 (" } else { "(10 (" });
    o.hex(NODE_ZONE);
    o.str(" 1 ");
    o.hex(pts.len() as u64);
    o.str(" 1 2)");
    o.str(if binary { "\n(" } else { "(\n" });
    for p in pts {
        if binary {
            o.bytes(&p[0].to_le_bytes());
            o.bytes(&p[1].to_le_bytes());
        } else {
            o.f64(p[0]);
            o.byte(b' ');
            o.f64(p[1]);
            o.byte(b'\n');
        }
        o.maybe_flush()?;
    }
    o.str(if binary {
        ")\nEnd of Binary Section   3010)\n"
    } else {
        "))\n"
    });
    Ok(())
}

/// Cell zones get ids 2, 3, … in zone order; empty zones are skipped.
fn write_cell_zones<W: Write + ?Sized>(mesh: &FaceMesh<'_>, o: &mut Out<'_, W>) -> Vec<ZoneName> {
    let mut names = Vec::new();
    let mut id = NODE_ZONE + 1;
    for (z, zone) in mesh.mesh().zones.iter().enumerate() {
        let cells = mesh.zone_cells(z);
        if cells.is_empty() {
            continue;
        }
        o.str("(12 (");
        o.hex(id);
        o.byte(b' ');
        o.hex(cells.start as u64 + 1);
        o.byte(b' ');
        o.hex(cells.end as u64);
        o.str(FLUID_QUAD);
        names.push(ZoneName {
            id,
            kind: "fluid",
            name: zone.name.clone(),
        });
        id += 1;
    }
    names
}

/// One face zone `(13 (id first last bc 2)(n0 n1 c0 c1 …))`; ids 1-based.
fn write_face_zone<W: Write + ?Sized>(
    id: u64,
    first: u64,
    bc: u64,
    faces: &[Face],
    binary: bool,
    o: &mut Out<'_, W>,
) -> io::Result<()> {
    o.str(if binary { "(2013 (" } else { "(13 (" });
    for v in [id, first, first + faces.len() as u64 - 1, bc] {
        o.hex(v);
        o.byte(b' ');
    }
    o.str("2)");
    o.str(if binary { "\n(" } else { "(\n" });
    for f in faces {
        let ids = [
            f.nodes[0] + 1,
            f.nodes[1] + 1,
            f.owner + 1,
            f.neighbour_cell().map_or(0, |n| n + 1),
        ];
        if binary {
            // validate() caps every id below i32::MAX, so u32 bits == i32 bits.
            for v in ids {
                o.bytes(&v.to_le_bytes());
            }
        } else {
            o.hex(ids[0] as u64);
            for v in &ids[1..] {
                o.byte(b' ');
                o.hex(*v as u64);
            }
            o.byte(b'\n');
        }
        o.maybe_flush()?;
    }
    o.str(if binary {
        ")\nEnd of Binary Section   2013)\n"
    } else {
        "))\n"
    });
    Ok(())
}
