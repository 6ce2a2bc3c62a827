//! Writing a run's results: the neutral writer model built from the mesh,
//! each format into a temporary name that is renamed only once every file
//! has been written, so an error or an interrupt never leaves a truncated
//! file under a final name.

use crate::mesh::QuadMesh;
use crate::patches::Assignment;
use crate::quality::{Metric, PerCell};
use crate::solver_checks::{checks_and_cell_figures, CellFigures, SolverChecks};
use crate::{in_flight, ArchmeshError};
use archmesh_writers::{
    fluent, foam, foam_case, vtk, BoundaryEdge, CellField, CellZone, FaceMesh, Mesh2d, ModelError,
    Patch,
};
use rayon::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Which files to write.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OutputOptions {
    /// Fluent `mesh.msh` (ASCII). Default true.
    pub msh: bool,
    /// Also `mesh_binary.msh` (sections 3010/2013). Default false.
    pub fluent_binary: bool,
    /// OpenFOAM case `openfoam/` with `constant/polyMesh` and `system/`. Default true.
    pub foam: bool,
    /// Encoding of the polyMesh's lists. Default binary.
    pub foam_format: foam::FoamFormat,
    /// `mesh.vtu` and `boundary.vtu`. Default true.
    pub vtu: bool,
    /// Also a legacy `mesh.vtk`. Default false.
    pub legacy_vtk: bool,
    /// OpenFOAM extrusion thickness in metres; None = 1 % of the domain's
    /// smaller extent. Default None.
    pub extrusion: Option<f64>,
    /// A runnable case (`0/`, `constant/`, solver `system/`) around the
    /// polyMesh. Default None: only what checkMesh needs.
    pub foam_case: Option<foam_case::CaseSetup>,
    /// Refuse (exit 3, nothing written) a mesh that a solver's own check
    /// fails (see `SolverChecks::failures`) instead of writing it with
    /// warnings. Default false.
    pub require_solver_checks: bool,
}

impl Default for OutputOptions {
    fn default() -> Self {
        OutputOptions {
            msh: true,
            fluent_binary: false,
            foam: true,
            foam_format: foam::FoamFormat::Binary,
            vtu: true,
            legacy_vtk: false,
            extrusion: None,
            foam_case: None,
            require_solver_checks: false,
        }
    }
}

/// Builds the writers' model: quads, patches, one fluid zone, the quality
/// metrics (`per_cell`, in quad order) and any extra per-cell fields as cell
/// data. Takes the mesh and the metrics over: each goes as soon as it is
/// converted, so the run does not hold them beside the whole model.
pub fn to_model(
    mesh: QuadMesh,
    patches: &Assignment,
    per_cell: PerCell,
    extra: Vec<CellField>,
) -> Mesh2d {
    let mut cell_fields = metric_fields(per_cell);
    cell_fields.extend(extra);
    let QuadMesh { points, quads, .. } = mesh;
    // The same two f64s in the same layout: the points are handed over,
    // not copied (a copy was 16 bytes a point of new pages to fill).
    let points: Vec<[f64; 2]> = bytemuck::allocation::cast_vec(points);
    Mesh2d {
        points,
        cell_zone: vec![0; quads.len()],
        cells: quads,
        zones: vec![CellZone {
            name: crate::patches::FLUID_ZONE.into(),
        }],
        boundary: patches
            .edges
            .iter()
            .zip(&patches.patch_of)
            .map(|(e, &p)| BoundaryEdge {
                nodes: *e,
                patch: p,
            })
            .collect(),
        patches: patches
            .patches
            .iter()
            .map(|p| Patch {
                name: p.name.clone(),
                kind: p.kind,
            })
            .collect(),
        cell_fields,
    }
}

/// The metrics as cell fields, in single precision (see [`CellField`]):
/// each column is converted and dropped before the next, so the model
/// never holds two copies of more than one.
fn metric_fields(per_cell: PerCell) -> Vec<CellField> {
    per_cell
        .into_columns()
        .into_iter()
        .zip(Metric::ALL)
        .map(|(values, m)| CellField {
            name: m.array_name().into(),
            values: single(values),
        })
        .collect()
}

/// `values` in single precision.
pub fn single(values: Vec<f64>) -> Vec<f32> {
    values.par_iter().map(|&x| x as f32).collect()
}

/// One staged file's size and the time its writer took (the bench's
/// writer throughput).
#[derive(Debug, Clone, serde::Serialize)]
pub struct FileWrite {
    /// The final path (in report.json with any bytes that are not UTF-8
    /// replaced, as JSON holds text).
    #[serde(serialize_with = "path_as_text")]
    pub path: PathBuf,
    pub bytes: u64,
    /// Seconds from the first byte to the last one handed to the kernel.
    pub seconds: f64,
}

fn path_as_text<S: serde::Serializer>(path: &Path, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&path.to_string_lossy())
}

/// The files a run may write straight into its output directory (the
/// OpenFOAM case goes into `openfoam/` below it).
pub const OUTPUT_NAMES: [&str; 7] = [
    "mesh.msh",
    "mesh_binary.msh",
    "mesh.vtu",
    "boundary.vtu",
    "mesh.vtk",
    "report.json",
    "preview.png",
];

/// The deepest folder on the way to `dir` that is in its way: a file, or
/// a symbolic link to nothing, with what it is.
fn blocking_ancestor(dir: &Path) -> Option<(PathBuf, String)> {
    for a in dir.ancestors().filter(|a| !a.as_os_str().is_empty()) {
        let Ok(meta) = std::fs::symlink_metadata(a) else {
            continue;
        };
        if a.is_dir() {
            return None;
        }
        let why = if meta.file_type().is_symlink() {
            match std::fs::read_link(a) {
                Ok(to) => format!(
                    "a symbolic link to {}, which is not a directory; make that directory",
                    to.display()
                ),
                Err(_) => "a symbolic link that leads nowhere; remove it".into(),
            }
        } else {
            "a file where the run needs a directory; move it away".into()
        };
        return Some((a.to_path_buf(), why));
    }
    None
}

/// Refuses, before any meshing, an output directory that is a file, and
/// one where the run would write over its own drawing (`preview.png`
/// given as the input and its folder as the output).
pub fn refuse_unusable_out_dir(out: &Path, drawing: &Path) -> Result<(), ArchmeshError> {
    if out.exists() && !out.is_dir() {
        return Err(ArchmeshError::Write {
            path: out.to_path_buf(),
            source: std::io::Error::new(
                std::io::ErrorKind::NotADirectory,
                "it is a file, not a directory",
            ),
        });
    }
    if let Some((blocker, why)) = blocking_ancestor(out) {
        return Err(ArchmeshError::Write {
            path: blocker,
            source: std::io::Error::new(std::io::ErrorKind::NotADirectory, why),
        });
    }
    let (Ok(out), Ok(drawing)) = (out.canonicalize(), drawing.canonicalize()) else {
        return Ok(());
    };
    let named_as_output = drawing.parent() == Some(out.as_path())
        && drawing
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| OUTPUT_NAMES.contains(&n));
    if named_as_output || drawing.starts_with(out.join("openfoam")) {
        return Err(ArchmeshError::Option {
            key: "out".into(),
            why: format!(
                "{} would write over the drawing {}; give another output directory",
                out.display(),
                drawing.display()
            ),
        });
    }
    Ok(())
}

/// Files written to temporary names, renamed together by `commit`.
pub struct Staged {
    pending: Vec<(PathBuf, PathBuf)>,
    /// Directories this run created, removed again (when empty) on abort.
    created: Vec<PathBuf>,
    /// Every file staged so far, in order.
    pub written: Vec<FileWrite>,
}

impl Staged {
    pub fn new() -> Self {
        Staged {
            pending: Vec::new(),
            created: Vec::new(),
            written: Vec::new(),
        }
    }

    /// Writes `path` through `write` into `path.tmp`.
    pub fn file(
        &mut self,
        path: &Path,
        write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> Result<(), ArchmeshError> {
        let tmp = self.prepare(path)?;
        let done = write_tmp(path, &tmp, write)?;
        self.written.push(done);
        Ok(())
    }

    /// Writes several files at once on rayon's pool; each is one writer
    /// into its own file, so the bytes do not depend on the thread count.
    /// The report lists them in the order given.
    ///
    /// Each worker takes the next job in `run_order` (indices into `jobs`)
    /// when it is free, so with the largest files first the last to finish
    /// is a small one; a fixed split of the list left one thread writing
    /// two of the largest files while the other idled.
    pub fn files_in_parallel(
        &mut self,
        jobs: Vec<WriteJob<'_>>,
        run_order: &[usize],
    ) -> Result<(), ArchmeshError> {
        use std::sync::Mutex;
        let n = jobs.len();
        let mut pending: Vec<Mutex<Option<(PathBuf, PathBuf, WriteFn<'_>)>>> =
            Vec::with_capacity(n);
        for job in jobs {
            let tmp = self.prepare(&job.path)?;
            pending.push(Mutex::new(Some((job.path, tmp, job.write))));
        }
        let order: Vec<usize> = run_order
            .iter()
            .copied()
            .filter(|&i| i < n)
            .chain((0..n).filter(|i| !run_order.contains(i)))
            .collect();
        let queue = Mutex::new(order.into_iter());
        let next = || -> Option<usize> { queue.lock().ok()?.next() };
        let results: Vec<Mutex<Option<Result<FileWrite, ArchmeshError>>>> =
            (0..n).map(|_| Mutex::new(None)).collect();
        let take = |i: usize| pending[i].lock().ok().and_then(|mut slot| slot.take());
        let workers = rayon::current_num_threads().min(n.max(1));
        (0..workers).into_par_iter().for_each(|_| {
            while let Some(i) = next() {
                if let Some((path, tmp, write)) = take(i) {
                    let r = write_tmp(&path, &tmp, write);
                    if let Ok(mut slot) = results[i].lock() {
                        *slot = Some(r);
                    }
                }
            }
        });
        for r in results {
            match r.into_inner().ok().flatten() {
                Some(r) => self.written.push(r?),
                None => {
                    return Err(ArchmeshError::Model(
                        "a file writer stopped without a result".into(),
                    ))
                }
            }
        }
        Ok(())
    }

    /// Creates `path`'s directory and registers its temporary name.
    fn prepare(&mut self, path: &Path) -> Result<PathBuf, ArchmeshError> {
        let tmp = tmp_name(path);
        if let Some(dir) = path.parent() {
            let mut missing = in_flight::create_dirs(dir).map_err(|source| {
                // "File exists" alone does not say which file.
                match blocking_ancestor(dir) {
                    Some((blocker, why)) => ArchmeshError::Write {
                        path: blocker,
                        source: std::io::Error::new(std::io::ErrorKind::NotADirectory, why),
                    },
                    None => ArchmeshError::Write {
                        path: path.to_path_buf(),
                        source,
                    },
                }
            })?;
            // Deepest first, so an abort can remove them in order.
            self.created.append(&mut missing);
            if let Some(name) = path.file_name().and_then(|n| n.to_str()) {
                in_flight::sweep_stale(dir, &[name]);
            }
        }
        self.pending.push((tmp.clone(), path.to_path_buf()));
        Ok(tmp)
    }

    /// Renames every staged file to its final name, in staging order, once
    /// no final name is a directory: a rename onto one fails, and would
    /// have left the files renamed before it beside the old ones after it.
    pub fn commit(self) -> Result<Vec<PathBuf>, ArchmeshError> {
        if let Some((_, fin)) = self.pending.iter().find(|(_, fin)| fin.is_dir()) {
            return Err(ArchmeshError::Write {
                path: fin.clone(),
                source: std::io::Error::new(
                    std::io::ErrorKind::IsADirectory,
                    "a directory has the file's name; move it away",
                ),
            });
        }
        let mut this = self;
        in_flight::commit(|| this.rename_all())
    }

    /// The renames of `commit`, and the temporary names renamed. A file
    /// leaves the pending list only once renamed, so if a rename fails, the
    /// drop removes the temporary files not yet renamed.
    fn rename_all(&mut self) -> (Result<Vec<PathBuf>, ArchmeshError>, Vec<PathBuf>) {
        let mut done = Vec::new();
        let mut renamed = Vec::new();
        let pending = std::mem::take(&mut self.pending);
        let mut left = pending.into_iter();
        while let Some((tmp, fin)) = left.next() {
            if let Err(source) = std::fs::rename(&tmp, &fin) {
                self.pending = std::iter::once((tmp, fin.clone())).chain(left).collect();
                return (Err(ArchmeshError::Write { path: fin, source }), renamed);
            }
            renamed.push(tmp);
            done.push(fin);
        }
        (Ok(done), renamed)
    }
}

impl Default for Staged {
    fn default() -> Self {
        Self::new()
    }
}

impl Drop for Staged {
    /// Anything not committed is removed.
    fn drop(&mut self) {
        for (tmp, _) in &self.pending {
            let _ = std::fs::remove_file(tmp);
        }
        if !self.pending.is_empty() {
            // remove_dir only removes empty directories: anything that was
            // there before, or holds other files, stays. Deepest first over
            // all of them: each staging listed its own deepest first, but a
            // later one can add a directory below an earlier one's (the
            // polyMesh's `system/` beside `constant/`), which left the
            // output directory and `openfoam/` behind.
            self.created
                .sort_by_key(|d| std::cmp::Reverse(d.components().count()));
            for dir in &self.created {
                let _ = std::fs::remove_dir(dir);
            }
        }
        let tmps: Vec<PathBuf> = self.pending.iter().map(|(tmp, _)| tmp.clone()).collect();
        in_flight::forget(&tmps, &self.created);
    }
}

/// A file to write: its final path and its writer.
pub struct WriteJob<'a> {
    pub path: PathBuf,
    pub write: WriteFn<'a>,
}

/// A writer of one file's bytes.
pub type WriteFn<'a> = Box<dyn FnOnce(&mut dyn Write) -> std::io::Result<()> + Send + 'a>;

/// Each file's write buffer, bytes. 256 KiB wrote as fast as 1 MiB on the
/// bench's runs (the page cache bounds the large ones) and kept 1.2 MB less
/// resident on small ones, where a buffer per writing thread is a share of
/// the peak (the skyline at 4 m: 26.4–27.7 → 25.2–27.1 MB); 64 KiB wrote
/// more slowly.
const WRITE_BUFFER_BYTES: usize = 1 << 18;

/// Writes into `tmp` (the staged name of `path`), flushed. Not fsynced: the
/// rename on commit keeps a failed, killed or crashed run from leaving a
/// partial file under a final name; surviving a power cut would need an
/// fsync of every file, which cost 15 % of the write stage at 2.3M quads.
fn write_tmp(
    path: &Path,
    tmp: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<FileWrite, ArchmeshError> {
    let fail = |source| ArchmeshError::Write {
        path: path.to_path_buf(),
        source,
    };
    let file = in_flight::create(tmp).map_err(fail)?;
    let start = std::time::Instant::now();
    let mut buf = std::io::BufWriter::with_capacity(WRITE_BUFFER_BYTES, CountingWriter::new(file));
    write(&mut buf).map_err(fail)?;
    let counted = buf.into_inner().map_err(|e| fail(e.into_error()))?;
    let done = FileWrite {
        path: path.to_path_buf(),
        bytes: counted.bytes,
        seconds: start.elapsed().as_secs_f64(),
    };
    Ok(done)
}

/// Counts the bytes that pass through to the file.
struct CountingWriter {
    inner: std::fs::File,
    bytes: u64,
}

impl CountingWriter {
    fn new(inner: std::fs::File) -> Self {
        CountingWriter { inner, bytes: 0 }
    }
}

impl Write for CountingWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.bytes += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

fn tmp_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

/// The model handed to the writers: its face list, checked, and what the
/// solvers' own checks will say of it, as a whole and cell by cell.
pub struct CheckedModel<'m> {
    pub faces: FaceMesh<'m>,
    pub checks: SolverChecks,
    pub figures: CellFigures,
}

/// Checks the model ([`Mesh2d::check`], then the edges as its face list is
/// built) and takes the solvers' checks on that face list, before any mesh
/// file is written: `mesh.vtu` carries their figures cell by cell, and a
/// mesh refused for them (`require_solver_checks`) has written nothing.
pub fn check_model(model: &Mesh2d) -> Result<CheckedModel<'_>, ArchmeshError> {
    let faces = model
        .check()
        .and_then(|cells| cells.faces())
        .map_err(not_writable)?;
    let (checks, figures) = checks_and_cell_figures(&faces);
    Ok(CheckedModel {
        faces,
        checks,
        figures,
    })
}

fn not_writable(e: ModelError) -> ArchmeshError {
    ArchmeshError::Model(format!("the mesh could not be handed to the writers: {e}"))
}

/// Stages every mesh file the options ask for, all at once
/// ([`Staged::files_in_parallel`]), from the checked model.
pub fn stage_mesh_files(
    staged: &mut Staged,
    dir: &Path,
    checked: &CheckedModel<'_>,
    opts: &OutputOptions,
    title: &str,
) -> Result<(), ArchmeshError> {
    let faces = &checked.faces;
    // The case files are checked against the patches before anything is
    // written, so a bad [openfoam] value leaves no file behind.
    let foam_files: Vec<(String, String)> = match &opts.foam_case {
        Some(setup) => {
            foam_case::case_files(faces.patches(), setup).map_err(|e| ArchmeshError::Option {
                key: "openfoam".into(),
                why: e.to_string(),
            })?
        }
        None => foam::system_files()
            .into_iter()
            .map(|(n, t)| (n.to_string(), t))
            .collect(),
    };
    let figures: Vec<vtk::CellArray<'_>> = CellFigures::NAMES
        .into_iter()
        .zip(checked.figures.columns())
        .map(|(name, values)| vtk::CellArray { name, values })
        .collect();
    if opts.foam {
        refuse_thin_extrusion(opts.extrusion, faces.mesh())?;
    }
    let jobs = mesh_file_jobs(dir, faces, &figures, opts, title);
    // Largest first: the volume file, then the largest file of faces, the
    // other big ones, the rest.
    let rank = |path: &Path| match path.file_name().and_then(|n| n.to_str()) {
        Some("mesh.vtu") => 0,
        Some("mesh.msh") => 1,
        Some("faces") => 2,
        Some("points" | "mesh_binary.msh" | "mesh.vtk") => 3,
        _ => 4,
    };
    let mut run_order: Vec<usize> = (0..jobs.len()).collect();
    run_order.sort_by_key(|&i| rank(&jobs[i].path));
    staged.files_in_parallel(jobs, &run_order)?;
    if opts.foam {
        let case = dir.join("openfoam");
        for (name, text) in foam_files {
            staged.file(&case.join(name), |w| w.write_all(text.as_bytes()))?;
        }
        staged.file(&case.join("case.foam"), |_| Ok(()))?;
    }
    Ok(())
}

/// The writers of every file the options ask for, in report order.
/// `figures`: the solvers' checks cell by cell, for the VTK files.
fn mesh_file_jobs<'a>(
    dir: &Path,
    faces: &'a FaceMesh<'_>,
    figures: &'a [vtk::CellArray<'a>],
    opts: &OutputOptions,
    title: &str,
) -> Vec<WriteJob<'a>> {
    let mut jobs: Vec<WriteJob<'a>> = Vec::new();
    let mut job = |path: PathBuf, write: WriteFn<'a>| jobs.push(WriteJob { path, write });
    if opts.msh {
        let o = fluent::FluentOptions {
            encoding: fluent::FluentEncoding::Ascii,
            comment: title.into(),
        };
        job(
            dir.join("mesh.msh"),
            Box::new(move |w| fluent::write_fluent(faces, &o, w)),
        );
    }
    if opts.fluent_binary {
        let o = fluent::FluentOptions {
            encoding: fluent::FluentEncoding::Binary,
            comment: title.into(),
        };
        job(
            dir.join("mesh_binary.msh"),
            Box::new(move |w| fluent::write_fluent(faces, &o, w)),
        );
    }
    if opts.vtu {
        job(
            dir.join("mesh.vtu"),
            Box::new(move |w| vtk::write_vtu_with(faces, figures, w)),
        );
        job(
            dir.join("boundary.vtu"),
            Box::new(move |w| vtk::write_boundary_vtu(faces, w)),
        );
    }
    if opts.legacy_vtk {
        job(
            dir.join("mesh.vtk"),
            Box::new(move |w| vtk::write_legacy_vtk_with(faces, figures, w)),
        );
    }
    if opts.foam {
        let dz = opts
            .extrusion
            .unwrap_or_else(|| default_extrusion(faces.mesh()));
        let format = opts.foam_format;
        let poly = dir.join("openfoam/constant/polyMesh");
        for name in foam::POLYMESH_FILES {
            let path = poly.join(name);
            job(
                path,
                if name == "points" {
                    Box::new(move |w| foam::write_points_as(faces, dz, format, w))
                } else {
                    Box::new(move |w| foam::write_polymesh_file_as(faces, name, dz, format, w))
                },
            );
        }
    }
    jobs
}

/// 1 % of the smaller side of the mesh's bounding box.
pub fn default_extrusion(model: &Mesh2d) -> f64 {
    let size = smaller_side(model);
    if size.is_finite() && size > 0.0 {
        0.01 * size
    } else {
        1.0
    }
}

/// The smaller side of the model's bounding box, metres.
fn smaller_side(model: &Mesh2d) -> f64 {
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in &model.points {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (hi[0] - lo[0]).min(hi[1] - lo[1])
}

/// The thinnest extrusion, as a share of the domain's smaller side: the
/// Reichstag case (its domain's smaller side 282 m) passes `checkMesh` at 1e-15 m
/// and fails it at 1e-20 m (57 faces skewed up to 379), though our own
/// solver checks, taken in 2D, pass; 1e-8 of the side leaves a wide margin
/// and refuses only slabs no one means.
const MIN_EXTRUSION_SHARE: f64 = 1e-8;

/// Refuses an `output.extrusion` too thin for the mesh's size.
fn refuse_thin_extrusion(extrusion: Option<f64>, model: &Mesh2d) -> Result<(), ArchmeshError> {
    let (Some(dz), side) = (extrusion, smaller_side(model)) else {
        return Ok(());
    };
    let least = MIN_EXTRUSION_SHARE * side;
    if !side.is_finite() || dz >= least {
        return Ok(());
    }
    Err(ArchmeshError::Option {
        key: "output.extrusion".into(),
        why: format!(
            "{} m is too thin for a domain whose smaller side is {} m (OpenFOAM's checkMesh finds such a slab's faces skewed); use at least {} m, or leave it out for 1 % of the domain's smaller side",
            crate::error::shown(dz),
            crate::error::shown(side),
            crate::error::shown(least)
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use archmesh_writers::PatchKind;

    /// A 3 × 2 grid of unit quads, every frame edge on one wall patch.
    fn grid() -> Mesh2d {
        let (nx, ny) = (3u32, 2u32);
        let id = |i: u32, j: u32| j * (nx + 1) + i;
        let points = (0..=ny)
            .flat_map(|j| (0..=nx).map(move |i| [f64::from(i), f64::from(j) + 0.1 * f64::from(i)]))
            .collect();
        let cells: Vec<[u32; 4]> = (0..ny)
            .flat_map(|j| {
                (0..nx).map(move |i| [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)])
            })
            .collect();
        let mut boundary = Vec::new();
        for i in 0..nx {
            boundary.push([id(i, 0), id(i + 1, 0)]);
            boundary.push([id(i + 1, ny), id(i, ny)]);
        }
        for j in 0..ny {
            boundary.push([id(nx, j), id(nx, j + 1)]);
            boundary.push([id(0, j + 1), id(0, j)]);
        }
        Mesh2d {
            points,
            cell_zone: vec![0; cells.len()],
            cell_fields: vec![CellField {
                name: "quality".into(),
                values: (0..cells.len()).map(|c| c as f32).collect(),
            }],
            cells,
            zones: vec![CellZone {
                name: "fluid".into(),
            }],
            boundary: boundary
                .into_iter()
                .map(|nodes| BoundaryEdge { nodes, patch: 0 })
                .collect(),
            patches: vec![Patch {
                name: "walls".into(),
                kind: PatchKind::Wall,
            }],
        }
    }

    fn every_file(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
        let mut out = Vec::new();
        let mut stack = vec![dir.to_path_buf()];
        while let Some(d) = stack.pop() {
            for entry in std::fs::read_dir(&d).expect("dir").flatten() {
                let p = entry.path();
                if p.is_dir() {
                    stack.push(p);
                } else {
                    let bytes = std::fs::read(&p).expect("file");
                    out.push((p.strip_prefix(dir).expect("inside").to_path_buf(), bytes));
                }
            }
        }
        out.sort();
        out
    }

    fn stage_on(threads: usize, model: &Mesh2d, dir: &Path) -> Result<(), ArchmeshError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| {
            let mut staged = Staged::new();
            let checked = check_model(model)?;
            stage_mesh_files(
                &mut staged,
                dir,
                &checked,
                &OutputOptions {
                    fluent_binary: true,
                    legacy_vtk: true,
                    ..Default::default()
                },
                "grid",
            )?;
            staged.commit().map(|_| ())
        })
    }

    /// The files are the same bytes on 1, 2 and 3 threads, and every file
    /// is there.
    #[test]
    fn the_files_do_not_depend_on_the_thread_count() {
        let model = grid();
        let runs: Vec<Vec<(PathBuf, Vec<u8>)>> = [1, 2, 3]
            .into_iter()
            .map(|threads| {
                let dir = tempfile::tempdir().expect("tempdir");
                stage_on(threads, &model, dir.path()).expect("written");
                every_file(dir.path())
            })
            .collect();
        let names: Vec<&Path> = runs[0].iter().map(|(p, _)| p.as_path()).collect();
        for want in [
            "mesh.msh",
            "mesh_binary.msh",
            "mesh.vtu",
            "boundary.vtu",
            "mesh.vtk",
        ] {
            assert!(
                names.contains(&Path::new(want)),
                "{want} missing from {names:?}"
            );
        }
        for f in foam::POLYMESH_FILES {
            let p = Path::new("openfoam/constant/polyMesh").join(f);
            assert!(names.contains(&p.as_path()), "{f} missing");
        }
        assert_eq!(runs[0], runs[1]);
        assert_eq!(runs[0], runs[2]);
    }

    /// One cell field per metric, named as `mesh.vtu` names it, holding
    /// that metric's column in single precision.
    #[test]
    fn metric_fields_are_one_column_per_metric() {
        // Rectangles i × 1 (aspect ratio 1 / i), each quad's metrics
        // worked out on its own as the reference.
        let rectangle = |i: u32| {
            let x = f64::from(i);
            crate::quality::quad_quality(
                [(0.0, 0.0), (x, 0.0), (x, 1.0), (0.0, 1.0)].map(|(x, y)| glam::DVec2::new(x, y)),
            )
        };
        let fields = metric_fields((1..=5).map(rectangle).collect());
        assert_eq!(fields.len(), Metric::ALL.len());
        for (f, m) in fields.iter().zip(Metric::ALL) {
            assert_eq!(f.name, m.array_name());
            // Each value rounded once, to the nearest single.
            let want: Vec<f32> = (1..=5).map(|i| m.of(&rectangle(i)) as f32).collect();
            assert!(f.values == want, "{}", f.name);
        }
        assert_eq!(fields[0].name, "aspect_ratio");
        approx::assert_relative_eq!(fields[0].values[2], 1.0 / 3.0, max_relative = 1e-7);
    }

    /// A rename that fails part way through the commit (the second file's
    /// final name is a directory that holds a file) is the run's error,
    /// and the temporary files not yet renamed are removed.
    #[test]
    fn a_failed_rename_leaves_no_temporary_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        let blocked = dir.path().join("b");
        std::fs::create_dir(&blocked).expect("dir");
        std::fs::write(blocked.join("inside"), b"x").expect("file");
        let mut staged = Staged::new();
        for name in ["a", "b", "c"] {
            staged
                .file(&dir.path().join(name), |w| w.write_all(name.as_bytes()))
                .expect("staged");
        }
        let err = staged.rename_all().0.expect_err("b cannot be replaced");
        drop(staged);
        assert!(err.to_string().contains('b'), "{err}");
        assert_eq!(
            names_in(dir.path()),
            ["a", "b"],
            "a renamed, b the directory it was"
        );
    }

    /// The commit itself sees the directory in the way before it renames
    /// anything: no file of the run replaces one of an earlier run.
    #[test]
    fn a_directory_in_the_way_stops_the_commit_before_any_rename() {
        let dir = tempfile::tempdir().expect("tempdir");
        std::fs::write(dir.path().join("a"), b"old").expect("file");
        std::fs::create_dir_all(dir.path().join("b/inside")).expect("dir");
        let mut staged = Staged::new();
        for name in ["a", "b", "c"] {
            staged
                .file(&dir.path().join(name), |w| w.write_all(name.as_bytes()))
                .expect("staged");
        }
        let err = staged.commit().expect_err("b is a directory").to_string();
        assert!(
            err.contains("/b: cannot write") && err.contains("directory"),
            "{err}"
        );
        assert_eq!(
            names_in(dir.path()),
            ["a", "b"],
            "nothing renamed, nothing left"
        );
        assert_eq!(std::fs::read(dir.path().join("a")).expect("a"), b"old");
    }

    /// The names in `dir`, sorted.
    fn names_in(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .expect("dir")
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    /// A model whose face list cannot be built (a boundary edge left out)
    /// is refused with the model's error, and no file is written.
    #[test]
    fn a_face_list_that_fails_leaves_no_file() {
        let mut model = grid();
        model.boundary.pop();
        for threads in [1, 2] {
            let dir = tempfile::tempdir().expect("tempdir");
            let err = stage_on(threads, &model, dir.path()).expect_err("refused");
            let text = err.to_string();
            assert!(
                text.contains("could not be handed to the writers"),
                "{text}"
            );
            assert!(text.contains("boundary"), "{text}");
            assert_eq!(every_file(dir.path()), Vec::new(), "{threads} thread(s)");
        }
    }

    /// A writer that fails part way through the staging (the model has a
    /// cell field of a name the VTU's solver figures use, which its writer
    /// refuses) is the run's error, and no file is left: neither the files
    /// already staged nor the temporary names.
    #[test]
    fn a_writer_that_fails_leaves_no_file() {
        let mut model = grid();
        model.cell_fields[0].name = CellFigures::NAMES[1].into();
        for threads in [1, 2] {
            let dir = tempfile::tempdir().expect("tempdir");
            let err = stage_on(threads, &model, dir.path()).expect_err("refused");
            assert!(err.to_string().contains(CellFigures::NAMES[1]), "{err}");
            assert_eq!(every_file(dir.path()), Vec::new(), "{threads} thread(s)");
        }
    }

    /// A run dropped before its commit (a refused mesh) removes the
    /// directories it made, nested ones too: the output directory, and
    /// `openfoam/` with its `constant/polyMesh` and `system`, staged by
    /// different files.
    #[test]
    fn an_uncommitted_run_leaves_no_directory_it_made() {
        let scratch = tempfile::tempdir().expect("tempdir");
        let out = scratch.path().join("run");
        {
            let mut staged = Staged::new();
            let model = grid();
            let checked = check_model(&model).expect("checked");
            stage_mesh_files(
                &mut staged,
                &out,
                &checked,
                &OutputOptions::default(),
                "grid",
            )
            .expect("staged");
            assert!(out.join("openfoam/system").is_dir());
        }
        assert!(
            !out.exists(),
            "left behind: {:?}",
            every_file(scratch.path())
        );
        assert_eq!(std::fs::read_dir(scratch.path()).unwrap().count(), 0);
    }
}
