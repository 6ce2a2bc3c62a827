//! Writing a run's results: the neutral writer model built from the mesh,
//! each format into a temporary name that is renamed only once every file
//! has been written, so an error or an interrupt never leaves a truncated
//! file under a final name.

use crate::mesh::QuadMesh;
use crate::patches::Assignment;
use crate::quality::{Metric, QuadQuality};
use crate::ArchmeshError;
use archmesh_writers::{
    fluent, foam, foam_case, vtk, BoundaryEdge, CellField, CellZone, Mesh2d, Patch,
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
    per_cell: Vec<QuadQuality>,
    extra: Vec<CellField>,
) -> Mesh2d {
    // Parallel collects (in order, so the same bytes): at millions of cells
    // these arrays are most of the model, and filling them is page faults.
    let mut cell_fields: Vec<CellField> = Metric::ALL
        .iter()
        .map(|m| CellField {
            name: m.array_name().into(),
            values: per_cell.par_iter().map(|q| m.of(q)).collect(),
        })
        .collect();
    drop(per_cell);
    cell_fields.extend(extra);
    let QuadMesh { points, quads, .. } = mesh;
    let points = points.par_iter().map(|p| [p.x, p.y]).collect();
    Mesh2d {
        points,
        cell_zone: vec![0; quads.len()],
        cells: quads,
        zones: vec![CellZone {
            name: "fluid".into(),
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

/// One staged file's size and the time its writer took (the bench's
/// writer throughput).
#[derive(Debug, Clone, serde::Serialize)]
pub struct FileWrite {
    /// The final path.
    pub path: PathBuf,
    pub bytes: u64,
    /// Seconds from the first byte to the last one handed to the kernel.
    pub seconds: f64,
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
        use std::sync::atomic::{AtomicUsize, Ordering};
        use std::sync::Mutex;
        let n = jobs.len();
        let mut pending: Vec<Mutex<Option<(PathBuf, PathBuf, WriteFn<'_>)>>> =
            Vec::with_capacity(n);
        for (path, write) in jobs {
            let tmp = self.prepare(&path)?;
            pending.push(Mutex::new(Some((path, tmp, write))));
        }
        let order: Vec<usize> = run_order
            .iter()
            .copied()
            .filter(|&i| i < n)
            .chain((0..n).filter(|i| !run_order.contains(i)))
            .collect();
        let results: Vec<Mutex<Option<Result<FileWrite, ArchmeshError>>>> =
            (0..n).map(|_| Mutex::new(None)).collect();
        let next = AtomicUsize::new(0);
        let take = |i: usize| pending[i].lock().ok().and_then(|mut slot| slot.take());
        (0..rayon::current_num_threads().min(n))
            .into_par_iter()
            .for_each(|_| {
                while let Some(&i) = order.get(next.fetch_add(1, Ordering::Relaxed)) {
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
            let mut missing: Vec<PathBuf> = dir
                .ancestors()
                .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
                .map(Path::to_path_buf)
                .collect();
            std::fs::create_dir_all(dir).map_err(|source| ArchmeshError::Write {
                path: path.to_path_buf(),
                source,
            })?;
            // Deepest first, so an abort can remove them in order.
            self.created.append(&mut missing);
        }
        self.pending.push((tmp.clone(), path.to_path_buf()));
        Ok(tmp)
    }

    /// Renames every staged file to its final name.
    pub fn commit(mut self) -> Result<Vec<PathBuf>, ArchmeshError> {
        let mut done = Vec::new();
        for (tmp, fin) in std::mem::take(&mut self.pending) {
            std::fs::rename(&tmp, &fin).map_err(|source| ArchmeshError::Write {
                path: fin.clone(),
                source,
            })?;
            done.push(fin);
        }
        Ok(done)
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
            // there before, or holds other files, stays.
            for dir in &self.created {
                let _ = std::fs::remove_dir(dir);
            }
        }
    }
}

/// A file to write: its final path and the writer.
pub type WriteJob<'a> = (PathBuf, WriteFn<'a>);

/// A writer of one file's bytes.
pub type WriteFn<'a> = Box<dyn FnOnce(&mut dyn Write) -> std::io::Result<()> + Send + 'a>;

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
    let file = std::fs::File::create(tmp).map_err(fail)?;
    let start = std::time::Instant::now();
    let mut buf = std::io::BufWriter::with_capacity(1 << 20, CountingWriter::new(file));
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

/// Stages every mesh file the options ask for.
pub fn stage_mesh_files(
    staged: &mut Staged,
    dir: &Path,
    model: &Mesh2d,
    opts: &OutputOptions,
    title: &str,
) -> Result<(), ArchmeshError> {
    let faces = model.validate().map_err(|e| {
        ArchmeshError::Model(format!("the mesh could not be handed to the writers: {e}"))
    })?;
    // The case files are checked against the patches before anything is
    // written, so a bad [openfoam] value leaves no file behind.
    let foam_files: Vec<(String, String)> = match &opts.foam_case {
        Some(setup) => {
            foam_case::case_files(&model.patches, setup).map_err(|e| ArchmeshError::Option {
                key: "openfoam".into(),
                why: e.to_string(),
            })?
        }
        None => foam::system_files()
            .into_iter()
            .map(|(n, t)| (n.to_string(), t))
            .collect(),
    };
    // The big files are written side by side; the small case files after.
    let mut jobs: Vec<WriteJob<'_>> = Vec::new();
    let faces = &faces;
    if opts.msh {
        let o = fluent::FluentOptions {
            encoding: fluent::FluentEncoding::Ascii,
            comment: title.into(),
        };
        jobs.push((
            dir.join("mesh.msh"),
            Box::new(move |w| fluent::write_fluent(faces, &o, w)),
        ));
    }
    if opts.fluent_binary {
        let o = fluent::FluentOptions {
            encoding: fluent::FluentEncoding::Binary,
            comment: title.into(),
        };
        jobs.push((
            dir.join("mesh_binary.msh"),
            Box::new(move |w| fluent::write_fluent(faces, &o, w)),
        ));
    }
    if opts.vtu {
        jobs.push((dir.join("mesh.vtu"), Box::new(|w| vtk::write_vtu(faces, w))));
        jobs.push((
            dir.join("boundary.vtu"),
            Box::new(|w| vtk::write_boundary_vtu(faces, w)),
        ));
    }
    if opts.legacy_vtk {
        jobs.push((
            dir.join("mesh.vtk"),
            Box::new(|w| vtk::write_legacy_vtk(faces, w)),
        ));
    }
    let case = dir.join("openfoam");
    if opts.foam {
        let dz = opts.extrusion.unwrap_or_else(|| default_extrusion(model));
        let format = opts.foam_format;
        for name in foam::POLYMESH_FILES {
            jobs.push((
                case.join("constant/polyMesh").join(name),
                Box::new(move |w| foam::write_polymesh_file_as(faces, name, dz, format, w)),
            ));
        }
    }
    // Largest first: the volume files, the faces, the rest.
    let rank = |path: &Path| match path.file_name().and_then(|n| n.to_str()) {
        Some("mesh.vtu") => 0,
        Some("points") => 1,
        Some("faces") => 2,
        Some("mesh.msh" | "mesh_binary.msh" | "mesh.vtk") => 3,
        _ => 4,
    };
    let mut run_order: Vec<usize> = (0..jobs.len()).collect();
    run_order.sort_by_key(|&i| rank(&jobs[i].0));
    staged.files_in_parallel(jobs, &run_order)?;
    if opts.foam {
        for (name, text) in foam_files {
            staged.file(&case.join(name), |w| w.write_all(text.as_bytes()))?;
        }
        staged.file(&case.join("case.foam"), |_| Ok(()))?;
    }
    Ok(())
}

/// 1 % of the smaller side of the mesh's bounding box.
pub fn default_extrusion(model: &Mesh2d) -> f64 {
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in &model.points {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let size = (hi[0] - lo[0]).min(hi[1] - lo[1]);
    if size.is_finite() && size > 0.0 {
        0.01 * size
    } else {
        1.0
    }
}
