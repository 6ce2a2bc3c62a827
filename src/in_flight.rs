//! The temporary files and directories this process is writing, so that
//! an interrupt (Ctrl-C, SIGTERM, SIGHUP) can remove them: the staging of
//! [`crate::output::Staged`] keeps a final name from ever holding a partial
//! file, but a run stopped by a signal unwinds nothing, and left its
//! `.NAME.PID.tmp` files (107 MB of them once) and the directories it had
//! made. A run killed outright (SIGKILL, the OOM killer) cannot clean up:
//! the next run into the same directory removes what a dead process left
//! ([`sweep_stale`]).
//!
//! One lock guards the list, the creation of every temporary file and the
//! commit's renames, so an interrupt either comes before a file exists (and
//! finds its name listed) or after the commit (and finds nothing of it).

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

/// What is being written now.
struct InFlight {
    files: Vec<PathBuf>,
    /// Directories made for the files, deepest last (removed deepest
    /// first, when empty).
    dirs: Vec<PathBuf>,
    /// Whether a commit has renamed files to their final names.
    committed: bool,
}

static IN_FLIGHT: Mutex<InFlight> = Mutex::new(InFlight {
    files: Vec::new(),
    dirs: Vec::new(),
    committed: false,
});

/// What an interrupt found: for its one line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Abandoned {
    /// Temporary files were being written, and were removed.
    Removed,
    /// None was in flight, and files had been committed: they are complete.
    AfterCommit,
    /// Nothing had been written yet.
    Nothing,
}

impl Abandoned {
    /// The interrupt's line on the terminal.
    pub fn message(self) -> &'static str {
        match self {
            Abandoned::Removed => "interrupted; the files being written were removed",
            Abandoned::AfterCommit => "interrupted after the files were written; they are complete",
            Abandoned::Nothing => "interrupted before any file was written",
        }
    }
}

/// The list, whatever a panicking holder left (a panic in a writer does not
/// hold the lock: files are created and renamed under it, nothing else).
fn lock() -> MutexGuard<'static, InFlight> {
    IN_FLIGHT
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Creates `tmp` and lists it, as one step under the lock.
pub(crate) fn create(tmp: &Path) -> std::io::Result<std::fs::File> {
    let mut list = lock();
    let file = std::fs::File::create(tmp)?;
    list.files.push(tmp.to_path_buf());
    Ok(file)
}

/// Creates `dir` and its missing ancestors and lists those it made,
/// deepest first, as one step under the lock (made outside it, a directory
/// could appear while an interrupt was removing the others, and stay).
pub(crate) fn create_dirs(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut list = lock();
    let missing: Vec<PathBuf> = dir
        .ancestors()
        .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
        .map(Path::to_path_buf)
        .collect();
    std::fs::create_dir_all(dir)?;
    list.dirs.extend(missing.iter().cloned());
    Ok(missing)
}

/// Runs `renames` under the lock (an interrupt waits for the commit to
/// end); it returns its result and the temporary names it renamed, which
/// are no longer listed.
pub(crate) fn commit<T>(renames: impl FnOnce() -> (T, Vec<PathBuf>)) -> T {
    let mut list = lock();
    let (done, renamed) = renames();
    list.files.retain(|f| !renamed.contains(f));
    list.committed |= !renamed.is_empty();
    done
}

/// No longer lists `files` and `dirs`: their staging removed or kept them.
pub(crate) fn forget(files: &[PathBuf], dirs: &[PathBuf]) {
    let mut list = lock();
    list.files.retain(|f| !files.contains(f));
    list.dirs.retain(|d| !dirs.contains(d));
}

/// Removes every listed temporary file, then every listed directory left
/// empty, and keeps the lock, so that no file is created or renamed after:
/// for a signal handler that exits next.
pub fn abandon_all() -> Abandoned {
    let mut list = lock();
    for file in &list.files {
        let _ = std::fs::remove_file(file);
    }
    let found = match (list.files.is_empty(), list.committed) {
        (true, false) => Abandoned::Nothing,
        (true, true) => Abandoned::AfterCommit,
        (false, _) => Abandoned::Removed,
    };
    list.dirs
        .sort_by_key(|d| std::cmp::Reverse(d.components().count()));
    for dir in &list.dirs {
        let _ = std::fs::remove_dir(dir);
    }
    std::mem::forget(list);
    found
}

/// Removes from `dir` the temporary files of `names` that a process no
/// longer running left (`.NAME.PID.tmp`, as the staging names them). Only
/// where the process table can be read (`/proc`); elsewhere nothing is
/// removed, since a live run's files must never be.
pub(crate) fn sweep_stale(dir: &Path, names: &[&str]) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(|n| stale_pid(n, names)) else {
            continue;
        };
        if pid != std::process::id() && !Path::new("/proc").join(pid.to_string()).exists() {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// The process id in `.NAME.PID.tmp`, if NAME is one of `names`.
fn stale_pid(file_name: &str, names: &[&str]) -> Option<u32> {
    let inner = file_name.strip_prefix('.')?.strip_suffix(".tmp")?;
    let (name, pid) = inner.rsplit_once('.')?;
    if !names.contains(&name) || pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_our_names_with_a_process_id_are_stale_candidates() {
        let names = ["mesh.msh", "report.json"];
        assert_eq!(stale_pid(".mesh.msh.123.tmp", &names), Some(123));
        assert_eq!(stale_pid(".report.json.7.tmp", &names), Some(7));
        assert_eq!(stale_pid(".mesh.msh.tmp", &names), None);
        assert_eq!(stale_pid(".mesh.msh.12a.tmp", &names), None);
        assert_eq!(stale_pid(".other.msh.123.tmp", &names), None);
        assert_eq!(stale_pid("mesh.msh.123.tmp", &names), None);
        assert_eq!(stale_pid(".mesh.msh.123", &names), None);
    }

    /// A dead process's temporary file goes; a live one's (this test's own
    /// process, and init's) and other files stay.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_dead_processs_files_are_swept_and_a_live_ones_kept() {
        let dir = tempfile::tempdir().expect("tempdir");
        // Process ids stop at 2^22 on Linux: this one is never running.
        let dead = format!(".mesh.msh.{}.tmp", (1u32 << 22) + 5);
        let mine = format!(".mesh.msh.{}.tmp", std::process::id());
        for name in [
            dead.as_str(),
            mine.as_str(),
            ".mesh.msh.1.tmp",
            "mesh.msh",
            ".x.9.tmp",
        ] {
            std::fs::write(dir.path().join(name), b"x").expect("file");
        }
        sweep_stale(dir.path(), &["mesh.msh"]);
        let mut left: Vec<String> = std::fs::read_dir(dir.path())
            .expect("dir")
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        let mut want = vec![
            mine,
            ".mesh.msh.1.tmp".into(),
            "mesh.msh".into(),
            ".x.9.tmp".into(),
        ];
        want.sort();
        assert_eq!(left, want);
    }
}
