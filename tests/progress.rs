//! What a run tells its `Progress`: every stage as it starts, and the
//! moment its freed memory can go back to the system (the binary trims the
//! heap there).

use archmesh::pipeline::Progress;
use archmesh::settings::{from_case_file, Overrides};
use std::path::Path;

/// Every call, in order: a stage's name, or "release".
#[derive(Default)]
struct Calls(Vec<&'static str>);

impl Progress for Calls {
    fn stage(&mut self, name: &'static str) {
        self.0.push(name);
    }

    fn release_freed_memory(&mut self) {
        self.0.push("release");
    }
}

#[test]
fn freed_memory_is_released_once_right_before_the_files() {
    let tmp = tempfile::tempdir().unwrap();
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/reichstag/case.toml");
    let overrides = Overrides {
        out_dir: Some(tmp.path().join("out")),
        cell_size: Some(1.6),
        ..Overrides::default()
    };
    let settings = from_case_file(&case, overrides).expect("the Reichstag case reads");
    let mut calls = Calls::default();
    let outcome = archmesh::run::run_mesh(&settings, &mut calls).expect("the run succeeds");

    let releases: Vec<usize> = (0..calls.0.len())
        .filter(|&i| calls.0[i] == "release")
        .collect();
    assert_eq!(releases.len(), 1, "one release in {:?}", calls.0);
    // The release comes right before the checks (which build the face
    // list the files are written from), the write stage last, and the
    // preview's came before them.
    assert_eq!(releases[0] + 3, calls.0.len(), "{:?}", calls.0);
    assert_eq!(calls.0[releases[0] + 1], "checks", "{:?}", calls.0);
    assert_eq!(calls.0.last(), Some(&"write"), "{:?}", calls.0);
    assert!(calls.0[..releases[0]].contains(&"preview"), "{:?}", calls.0);
    // The preview is staged early but committed with the rest; the
    // report's writes are the mesh files', every file but those two.
    let out = tmp.path().join("out");
    assert!(out.join("preview.png").is_file());
    let written: Vec<&Path> = outcome
        .report
        .writes
        .iter()
        .map(|w| w.path.as_path())
        .collect();
    let mesh_files: Vec<&Path> = outcome
        .files
        .iter()
        .map(|f| f.as_path())
        .filter(|f| !f.ends_with("preview.png") && !f.ends_with("report.json"))
        .collect();
    assert!(!written.is_empty());
    assert_eq!(written, mesh_files);
    assert_eq!(outcome.files.len(), mesh_files.len() + 2);
    // Nothing is left under a temporary name.
    let mut dirs = vec![out];
    while let Some(d) = dirs.pop() {
        for entry in std::fs::read_dir(&d).unwrap().flatten() {
            let p = entry.path();
            assert!(
                !p.to_string_lossy().ends_with(".tmp"),
                "{} left",
                p.display()
            );
            if p.is_dir() {
                dirs.push(p);
            }
        }
    }
}
