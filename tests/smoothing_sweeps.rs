//! How many smoothing sweeps a case file gets: 10 before refinement and 6
//! after by default, 10 after in the paper's layer mode (its table bounds
//! swing with the core), and `mesh.smoothing_iterations` sets both.
use archmesh::settings::{from_case_file, Overrides};

/// (before, after) refinement for a case file with these extra lines.
fn sweeps(extra: &str) -> (u32, u32) {
    let dir = tempfile::Builder::new()
        .prefix("archmesh-sweeps-")
        .tempdir()
        .expect("scratch dir");
    image::GrayImage::from_fn(40, 30, |x, y| {
        image::Luma([if x > 15 && y > 20 { 0 } else { 255 }])
    })
    .save(dir.path().join("box.png"))
    .unwrap();
    let case = dir.path().join("case.toml");
    std::fs::write(
        &case,
        format!("image = \"box.png\"\npixel_size = 0.1\n{extra}"),
    )
    .unwrap();
    let s = from_case_file(&case, Overrides::default()).expect("settings");
    (s.core.smooth.iterations, s.core.smooth.refined_iterations)
}

#[test]
fn the_default_takes_fewer_sweeps_after_refinement() {
    assert_eq!(sweeps(""), (10, 6));
    assert_eq!(
        sweeps("[boundary_layer]\nfirst_height = 0.01\nlayers = 3\n"),
        (10, 6)
    );
}

#[test]
fn the_paper_mode_keeps_ten_after_refinement() {
    assert_eq!(
        sweeps("[boundary_layer]\npaper_steps = [[60, 0.01]]\n"),
        (10, 10)
    );
}

#[test]
fn the_case_key_sets_both() {
    assert_eq!(sweeps("[mesh]\nsmoothing_iterations = 8\n"), (8, 8));
    assert_eq!(
        sweeps("[mesh]\nsmoothing_iterations = 4\n[boundary_layer]\npaper_steps = [[60, 0.01]]\n"),
        (4, 4)
    );
}
