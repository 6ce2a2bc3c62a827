//! Test meshes shared by the integration tests.
#![allow(dead_code)]

use archmesh_writers::{BoundaryEdge, CellField, CellZone, Mesh2d, Patch, PatchKind};

/// Tiny deterministic generator (splitmix64), so tests need no RNG crate.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [-1, 1).
    pub fn signed_unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Two unit quads side by side, x in [0,2], y in [0,1], like the reference
/// `two_quads.msh`: walls top and bottom, inlet left, outlet right.
pub fn two_quads() -> Mesh2d {
    let e = |a, b, patch| BoundaryEdge {
        nodes: [a, b],
        patch,
    };
    Mesh2d {
        points: vec![[0., 0.], [1., 0.], [2., 0.], [0., 1.], [1., 1.], [2., 1.]],
        cells: vec![[0, 1, 4, 3], [1, 2, 5, 4]],
        cell_zone: vec![0, 0],
        zones: vec![CellZone {
            name: "fluid".into(),
        }],
        boundary: vec![
            e(0, 1, 0),
            e(4, 3, 0),
            e(1, 2, 0),
            e(5, 4, 0),
            e(3, 0, 1),
            e(2, 5, 2),
        ],
        patches: vec![
            Patch {
                name: "walls".into(),
                kind: PatchKind::Wall,
            },
            Patch {
                name: "inlet".into(),
                kind: PatchKind::VelocityInlet,
            },
            Patch {
                name: "outlet".into(),
                kind: PatchKind::PressureOutlet,
            },
        ],
        cell_fields: vec![CellField {
            name: "quality".into(),
            values: vec![1.0, 0.5],
        }],
    }
}

/// Side of a grid cell: 0 bottom, 1 right, 2 top, 3 left (= local edge k).
pub type Side = usize;

/// Builds an `nx`×`ny` grid over [0, nx·h]×[0, ny·h] keeping the cells where
/// `keep(i, j)`; points off the outer frame jittered by up to `jitter·h` (keep < 0.25 for valid
/// quads); boundary edge patch from `patch_of(side, i, j)`, zone from
/// `zone_of(i, j)`. Unused points are dropped.
#[allow(clippy::too_many_arguments)]
pub fn grid(
    nx: usize,
    ny: usize,
    h: f64,
    jitter: f64,
    rng: &mut Rng,
    keep: &dyn Fn(usize, usize) -> bool,
    patch_of: &mut dyn FnMut(Side, usize, usize) -> u32,
    zone_of: &mut dyn FnMut(usize, usize) -> u32,
) -> Mesh2d {
    let kept = |i: isize, j: isize| {
        i >= 0 && j >= 0 && (i as usize) < nx && (j as usize) < ny && keep(i as usize, j as usize)
    };
    let mut id = vec![u32::MAX; (nx + 1) * (ny + 1)];
    let mut m = Mesh2d::default();
    let mut pid = |m: &mut Mesh2d, rng: &mut Rng, i: usize, j: usize| {
        let slot = &mut id[j * (nx + 1) + i];
        if *slot == u32::MAX {
            *slot = m.points.len() as u32;
            // Outer-frame points stay put so straight patches stay planar
            // (OpenFOAM rejects a non-planar symmetryPlane).
            let inner = i > 0 && j > 0 && i < nx && j < ny;
            let amp = if inner { jitter * h } else { 0.0 };
            let (dx, dy) = (rng.signed_unit() * amp, rng.signed_unit() * amp);
            m.points.push([i as f64 * h + dx, j as f64 * h + dy]);
        }
        *slot
    };
    for j in 0..ny {
        for i in 0..nx {
            if !keep(i, j) {
                continue;
            }
            let c = [
                pid(&mut m, rng, i, j),
                pid(&mut m, rng, i + 1, j),
                pid(&mut m, rng, i + 1, j + 1),
                pid(&mut m, rng, i, j + 1),
            ];
            m.cells.push(c);
            m.cell_zone.push(zone_of(i, j));
            let (ii, jj) = (i as isize, j as isize);
            let nbr = [(ii, jj - 1), (ii + 1, jj), (ii, jj + 1), (ii - 1, jj)];
            for (k, &(a, b)) in nbr.iter().enumerate() {
                if !kept(a, b) {
                    m.boundary.push(BoundaryEdge {
                        nodes: [c[k], c[(k + 1) % 4]],
                        patch: patch_of(k, i, j),
                    });
                }
            }
        }
    }
    m
}

/// A jittered 20×10 grid (h = 0.1 m) with 4 patches (ground wall, inlet,
/// outlet, top symmetry), two zones interleaved by column parity (so writers
/// must renumber) and a cell field.
pub fn jittered_grid() -> Mesh2d {
    let (nx, ny) = (20, 10);
    let mut rng = Rng(42);
    let mut m = grid(
        nx,
        ny,
        0.1,
        0.2,
        &mut rng,
        &|_, _| true,
        &mut |side, _, _| match side {
            0 => 0,
            3 => 1,
            1 => 2,
            _ => 3,
        },
        &mut |i, _| (i < nx / 2) as u32,
    );
    m.patches = vec![
        Patch {
            name: "ground".into(),
            kind: PatchKind::Wall,
        },
        Patch {
            name: "inlet".into(),
            kind: PatchKind::VelocityInlet,
        },
        Patch {
            name: "outlet".into(),
            kind: PatchKind::PressureOutlet,
        },
        Patch {
            name: "top".into(),
            kind: PatchKind::Symmetry,
        },
    ];
    m.zones = vec![
        CellZone {
            name: "downstream".into(),
        },
        CellZone {
            name: "upstream".into(),
        },
    ];
    let values = (0..m.cells.len()).map(|c| c as f32 * 0.5).collect();
    m.cell_fields = vec![CellField {
        name: "cell_id_half".into(),
        values,
    }];
    m
}

/// Writes every format for `m` into `dir` (created): `mesh.msh`,
/// `mesh_binary.msh`, `mesh.vtu`, `mesh.vtk`, `boundary.vtu` and an OpenFOAM
/// case `openfoam/` (polyMesh with dz = `dz` m, system files, `case.foam`).
pub fn write_all(m: &Mesh2d, dir: &std::path::Path, dz: f64) {
    use archmesh_writers::fluent::{write_fluent, FluentEncoding, FluentOptions};
    use archmesh_writers::{foam::FoamFormat, vtk};
    use std::fs::File;
    use std::io::BufWriter;
    let fm = m.validate().expect("test mesh is valid");
    write_foam_case(&fm, &dir.join("openfoam"), dz, FoamFormat::Ascii);
    let create = |p: std::path::PathBuf| BufWriter::new(File::create(p).expect("create"));
    for (name, encoding) in [
        ("mesh.msh", FluentEncoding::Ascii),
        ("mesh_binary.msh", FluentEncoding::Binary),
    ] {
        let opts = FluentOptions {
            encoding,
            comment: "archmesh-writers test".into(),
        };
        write_fluent(&fm, &opts, &mut create(dir.join(name))).expect("fluent");
    }
    vtk::write_vtu(&fm, create(dir.join("mesh.vtu"))).expect("vtu");
    vtk::write_legacy_vtk(&fm, create(dir.join("mesh.vtk"))).expect("vtk");
    vtk::write_boundary_vtu(&fm, create(dir.join("boundary.vtu"))).expect("boundary vtu");
}

/// An OpenFOAM case in `case`: the polyMesh in `format`, the `system/`
/// files checkMesh needs, and an empty `case.foam`.
pub fn write_foam_case(
    fm: &archmesh_writers::FaceMesh<'_>,
    case: &std::path::Path,
    dz: f64,
    format: archmesh_writers::foam::FoamFormat,
) {
    use archmesh_writers::foam;
    let poly = case.join("constant/polyMesh");
    std::fs::create_dir_all(&poly).expect("mkdir");
    std::fs::create_dir_all(case.join("system")).expect("mkdir");
    for name in foam::POLYMESH_FILES {
        let mut file =
            std::io::BufWriter::new(std::fs::File::create(poly.join(name)).expect("create"));
        foam::write_polymesh_file_as(fm, name, dz, format, &mut file).expect("foam");
    }
    for (rel, text) in foam::system_files() {
        std::fs::write(case.join(rel), text).expect("system file");
    }
    std::fs::write(case.join("case.foam"), "").expect("case.foam");
}

/// A fresh scratch directory under the system temp dir, removed when the
/// returned guard is dropped.
pub fn scratch_dir(tag: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("archmesh-writers-{tag}-"))
        .tempdir()
        .expect("mkdir scratch")
}
