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
    assert_eq!(
        calls.0.get(releases[0] + 1),
        Some(&"write"),
        "{:?}",
        calls.0
    );
    assert!(calls.0.contains(&"preview"), "{:?}", calls.0);
    // The preview is staged early but committed with the rest, and the
    // report's writes stay the mesh files'.
    let out = tmp.path().join("out");
    assert!(out.join("preview.png").is_file());
    assert!(outcome.files.iter().any(|f| f.ends_with("preview.png")));
    assert!(!outcome.report.writes.is_empty());
    assert!(outcome
        .report
        .writes
        .iter()
        .all(|w| !w.path.ends_with("preview.png")));
}
