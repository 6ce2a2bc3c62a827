//! The binary's contract on bad input: a one-line error naming the file,
//! key or value, a non-zero exit, and nothing written.
use std::path::{Path, PathBuf};
use std::process::Command;

fn archmesh(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_archmesh"))
        .args(args)
        .output()
        .expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `archmesh mesh IMAGE --pixel-size PIXEL --out OUT --quiet EXTRA…`.
fn mesh_image(image: &Path, pixel: &str, out: &Path, extra: &[&str]) -> (i32, String) {
    let mut args = vec![
        "mesh",
        image.to_str().unwrap(),
        "--pixel-size",
        pixel,
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    archmesh(&args)
}

/// The run's report.json in output directory `out`.
fn report_in(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap()
}

/// A fresh directory for one test, removed when the test ends.
fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("archmesh-cli-{name}-"))
        .tempdir()
        .expect("scratch dir")
}

fn assert_refused(args: &[&str], out: &Path, needle: &str) {
    let (code, err) = archmesh(args);
    assert_ne!(code, 0, "{args:?} must fail");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert!(err.contains(needle), "`{needle}` missing in: {err}");
    assert!(
        !out.exists()
            || std::fs::read_dir(out)
                .map(|mut d| d.next().is_none())
                .unwrap_or(true),
        "nothing written to {}",
        out.display()
    );
}

/// A drawing too large for the memory the run may take (here an
/// address-space limit, `ulimit -v`) is refused in one line before it is
/// decoded; the failed allocation had aborted the run (SIGABRT).
#[cfg(target_os = "linux")]
#[test]
fn a_drawing_too_large_for_memory_is_refused_before_decoding() {
    let tmp = scratch("huge");
    let d = tmp.path();
    let png = d.join("huge.png");
    image::GrayImage::from_fn(8000, 8000, |x, y| {
        image::Luma([if (3000..5000).contains(&x) && y > 3000 {
            0
        } else {
            255
        }])
    })
    .save(&png)
    .unwrap();
    let out = d.join("out");
    // 8000² px need about 305 MB to read; the limit leaves the binary less.
    let run = std::process::Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 250000 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_archmesh"))
        .args([
            "mesh",
            png.to_str().unwrap(),
            "--pixel-size",
            "0.01",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("8000 x 8000 px") && err.contains("huge.png"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn missing_image_is_named() {
    let tmp = scratch("missing");
    let d = tmp.path();
    let out = d.join("out");
    assert_refused(
        &[
            "mesh",
            d.join("nope.png").to_str().unwrap(),
            "--pixel-size",
            "0.1",
            "--out",
            out.to_str().unwrap(),
        ],
        &out,
        "nope.png",
    );
}

#[test]
fn empty_and_corrupt_images_are_refused() {
    let tmp = scratch("corrupt");
    let d = tmp.path();
    std::fs::write(d.join("empty.png"), b"").unwrap();
    std::fs::write(d.join("junk.png"), b"not an image at all").unwrap();
    let out = d.join("out");
    assert_refused(
        &[
            "mesh",
            d.join("empty.png").to_str().unwrap(),
            "--pixel-size",
            "0.1",
            "--out",
            out.to_str().unwrap(),
        ],
        &out,
        "empty",
    );
    assert_refused(
        &[
            "mesh",
            d.join("junk.png").to_str().unwrap(),
            "--pixel-size",
            "0.1",
            "--out",
            out.to_str().unwrap(),
        ],
        &out,
        "junk.png",
    );
}

fn write_png(path: &Path, f: impl Fn(u32, u32) -> u8) {
    let img = image::GrayImage::from_fn(80, 60, |x, y| image::Luma([f(x, y)]));
    img.save(path).unwrap();
}

/// A block standing on the bottom edge of an 80×60 drawing, in `dir`.
fn box_png(dir: &Path) -> std::path::PathBuf {
    let png = dir.join("box.png");
    write_png(&png, |x, y| {
        if (30..50).contains(&x) && y > 30 {
            0
        } else {
            255
        }
    });
    png
}

/// The first lines of a case file meshing [`box_png`]'s drawing at 0.1 m
/// per pixel.
const BOX_CASE_LINES: &str = "image = \"box.png\"\npixel_size = 0.1\n";

/// A case file `name` in `dir`: [`BOX_CASE_LINES`], then `body` (its tables).
fn box_case(dir: &Path, name: &str, body: &str) -> std::path::PathBuf {
    box_png(dir);
    let case = dir.join(name);
    std::fs::write(&case, format!("{BOX_CASE_LINES}{body}")).unwrap();
    case
}

/// `archmesh mesh CASE --out OUT --quiet EXTRA…`.
fn mesh_case(case: &Path, out: &Path, extra: &[&str]) -> (i32, String) {
    let mut args = vec![
        "mesh",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    archmesh(&args)
}

#[test]
fn bad_values_are_named() {
    let tmp = scratch("values");
    let d = tmp.path();
    let png = box_png(d);
    let out = d.join("out");
    let p = png.to_str().unwrap();
    let o = out.to_str().unwrap();
    assert_refused(
        &["mesh", p, "--pixel-size", "0", "--out", o],
        &out,
        "pixel_size",
    );
    assert_refused(
        &["mesh", p, "--pixel-size", "-1", "--out", o],
        &out,
        "pixel_size",
    );
    assert_refused(&["mesh", p, "--out", o], &out, "pixel_size");
    for (size, needle) in [
        ("1e160", "1e160 m per pixel is outside 1e-12 … 1e6"),
        ("1e-300", "1e-300 m per pixel is outside"),
    ] {
        let (code, err) = mesh_image(&png, size, &out, &[]);
        assert_eq!(code, 1, "{err}");
        assert!(
            err.contains(&format!("option `pixel_size`: {needle}")),
            "{err}"
        );
        assert!(!out.exists());
    }
    assert_refused(
        &[
            "mesh",
            p,
            "--pixel-size",
            "0.1",
            "--isovalue",
            "300",
            "--out",
            o,
        ],
        &out,
        "isovalue",
    );
    let black = d.join("black.png");
    write_png(&black, |_, _| 0);
    assert_refused(
        &[
            "mesh",
            black.to_str().unwrap(),
            "--pixel-size",
            "0.1",
            "--out",
            o,
        ],
        &out,
        "no pixel",
    );
}

/// Writes `text` to `case`, then [`assert_refused`] on meshing it into `out`.
fn assert_case_refused(case: &Path, text: &str, out: &Path, needle: &str) {
    std::fs::write(case, text).unwrap();
    let args = [
        "mesh",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    assert_refused(&args, out, needle);
}

#[test]
fn case_file_errors_name_the_key() {
    let tmp = scratch("case");
    let d = tmp.path();
    box_png(d);
    let out = d.join("out");
    let case = d.join("case.toml");
    let refused = |text: &str, needle: &str| assert_case_refused(&case, text, &out, needle);
    refused(
        &format!("{BOX_CASE_LINES}[mesh]\nrefine_levles = 2\n"),
        "refine_levles",
    );
    refused(
        &format!("{BOX_CASE_LINES}[mesh]\nretry_below_quality = 1.5\n"),
        "retry_below_quality",
    );
    refused("image = \"box.png\"\npixel_size = \"big\"\n", "line 2");
}

/// Patch names are refused before any meshing, with the key that sets
/// them; two sides may share a name only with the same type (the second
/// side took the first one's type before: a symmetry top became a wall).
#[test]
fn patch_names_are_checked_before_meshing() {
    let tmp = scratch("patch-names");
    let d = tmp.path();
    box_png(d);
    let out = d.join("out");
    let case = d.join("case.toml");
    let refused = |patches: &str, needle: &str| {
        let text = format!("{BOX_CASE_LINES}[patches]\n{patches}");
        assert_case_refused(&case, &text, &out, needle);
    };
    refused(
        "bottom = { name = \"ground\", type = \"wall\" }\ntop = { name = \"ground\", type = \"symmetry\" }\n",
        "option `patches.top.name`: \"ground\" is also patches.bottom's name, whose type is wall, not symmetry",
    );
    refused(
        "left = { name = \"my inlet\", type = \"velocity-inlet\" }\n",
        "option `patches.left.name`: \"my inlet\" is not a valid patch name",
    );
    refused(
        "wall = { name = \"fluid\", type = \"wall\" }\n",
        "option `patches.wall.name`: \"fluid\" is a name the writers use",
    );
    refused(
        "walls_per_object = true\ntop = { name = \"wall_2\", type = \"symmetry\" }\n",
        "option `patches.top.name`: \"wall_2\" is the name of one of the per-object wall patches",
    );
    // The same name and type: one patch of both sides' faces.
    std::fs::write(
        &case,
        format!("{BOX_CASE_LINES}[patches]\nleft = {{ name = \"sides\", type = \"symmetry\" }}\nright = {{ name = \"sides\", type = \"symmetry\" }}\n"),
    )
    .unwrap();
    let (code, err) = mesh_case(&case, &out, &["--formats", "vtu"]);
    assert_eq!(code, 0, "{err}");
    let names: Vec<String> = report_in(&out)["patches"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(
        names.iter().filter(|n| *n == "sides").count(),
        1,
        "{names:?}"
    );
}

#[test]
fn all_fluid_image_meshes_and_writes_everything() {
    let tmp = scratch("white");
    let d = tmp.path();
    let png = d.join("white.png");
    write_png(&png, |_, _| 255);
    let out = d.join("out");
    let (code, err) = mesh_image(&png, "0.05", &out, &[]);
    assert_eq!(code, 0, "{err}");
    for f in [
        "mesh.msh",
        "mesh.vtu",
        "boundary.vtu",
        "report.json",
        "preview.png",
        "openfoam/constant/polyMesh/faces",
    ] {
        assert!(out.join(f).is_file(), "{f} written");
    }
    let report = report_in(&out);
    assert!(report["cells"].as_u64().unwrap() > 0);
    assert!(
        report["quality_verdict"]["scaled_jacobian"]["min"]
            .as_f64()
            .unwrap()
            > 0.99,
        "a uniform grid is all squares"
    );
}

/// The largest peak resident memory of any child process waited for so
/// far, in bytes, as the kernel accounts it.
#[cfg(target_os = "linux")]
fn children_peak_bytes() -> u64 {
    use nix::sys::resource::{getrusage, UsageWho};
    let usage = getrusage(UsageWho::RUSAGE_CHILDREN).expect("getrusage");
    usage.max_rss() as u64 * 1024
}

#[test]
#[cfg(target_os = "linux")]
fn every_stage_reports_its_time_and_the_peak_memory_so_far() {
    let tmp = scratch("peaks");
    let d = tmp.path();
    let png = d.join("block.png");
    write_png(&png, |x, y| {
        if (20..40).contains(&x) && y >= 30 {
            0
        } else {
            255
        }
    });
    let out = d.join("out");
    let (code, err) = mesh_image(
        &png,
        "0.05",
        &out,
        &["--first-height", "0.005", "--layers", "3"],
    );
    assert_eq!(code, 0, "{err}");
    let report = report_in(&out);
    let timings = report["timings"].as_array().unwrap();
    let stages: Vec<&str> = timings
        .iter()
        .map(|t| t["stage"].as_str().unwrap())
        .collect();
    for stage in [
        "field", "contour", "smooth", "layers", "preview", "quality", "write",
    ] {
        assert!(stages.contains(&stage), "{stage} in {stages:?}");
    }
    let peaks: Vec<u64> = timings
        .iter()
        .map(|t| t["peak_rss_bytes"].as_u64().expect("a peak per stage"))
        .collect();
    // A high-water mark: it never falls, and a process that decoded an
    // image and meshed it holds more than a megabyte.
    assert!(peaks.windows(2).all(|w| w[0] <= w[1]), "{peaks:?}");
    assert!(peaks[0] > 1 << 20, "{peaks:?}");
    // The kernel's own account of the child, once it has exited, is at
    // least the mark the child read of itself before it ended.
    let last = *peaks.last().unwrap();
    assert!(
        last <= children_peak_bytes(),
        "{last} above the kernel's {}",
        children_peak_bytes()
    );
}

#[test]
fn unwritable_output_is_refused() {
    let tmp = scratch("unwritable");
    let d = tmp.path();
    let png = d.join("box.png");
    write_png(&png, |_, _| 255);
    let blocker = d.join("file");
    std::fs::write(&blocker, b"x").unwrap();
    let out = blocker.join("sub");
    let (code, err) = archmesh(&[
        "mesh",
        png.to_str().unwrap(),
        "--pixel-size",
        "0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("cannot write"), "{err}");
}

#[test]
fn yplus_reproduces_the_worked_example() {
    let out = Command::new(env!("CARGO_BIN_EXE_archmesh"))
        .args([
            "yplus",
            "--velocity",
            "10",
            "--density",
            "1.205",
            "--viscosity",
            "1.805e-5",
            "--length",
            "1",
            "--yplus",
            "1",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Hand computation (NOTES worked example): Re = 1.205·10·1/1.805e-5.
    assert!((v["reynolds"].as_f64().unwrap() - 667_590.0).abs() < 1.0);
    assert!((v["wall_distance"].as_f64().unwrap() - 3.34e-5).abs() < 0.01e-5);
    assert!(
        (v["first_cell_height"].as_f64().unwrap() - 2.0 * v["wall_distance"].as_f64().unwrap())
            .abs()
            < 1e-15
    );
}

/// `boundary_layer.frame_walls` (and `--frame-wall-layers`): refused
/// without layers, in the paper's mode and with no wall side; on, the
/// ground's faces all stand under first-layer cells of the target height.
#[test]
fn frame_wall_layers_are_checked_and_layer_the_ground() {
    let tmp = scratch("frame-walls");
    let d = tmp.path();
    let out = d.join("out");
    let case = d.join("case.toml");
    box_png(d);
    let needle = "option `boundary_layer.frame_walls`";
    assert_case_refused(
        &case,
        &format!("{BOX_CASE_LINES}[boundary_layer]\nframe_walls = true\n"),
        &out,
        needle,
    );
    assert_case_refused(
        &case,
        &format!("{BOX_CASE_LINES}[boundary_layer]\nframe_walls = true\npaper_steps = [[100, 0.01]]\nfirst_height = 0.01\n"),
        &out,
        needle,
    );
    assert_case_refused(
        &case,
        &format!("{BOX_CASE_LINES}[patches]\nbottom = {{ name = \"floor\", type = \"symmetry\" }}\n[boundary_layer]\nfirst_height = 0.01\nlayers = 3\nframe_walls = true\n"),
        &out,
        needle,
    );
    let layered = |flag: &[&str]| {
        let text = format!("{BOX_CASE_LINES}[boundary_layer]\nfirst_height = 0.01\nlayers = 3\n");
        std::fs::write(&case, text).unwrap();
        let mut extra = vec!["--formats", "vtu"];
        extra.extend_from_slice(flag);
        let (code, err) = mesh_case(&case, &out, &extra);
        assert_eq!(code, 0, "{err}");
        report_in(&out)
    };
    let plain = layered(&[]);
    let grounded = layered(&["--frame-wall-layers"]);
    let cells = |r: &serde_json::Value| r["boundary_layer"]["cells"].as_u64().unwrap();
    let ground_faces = grounded["patches"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "ground")
        .and_then(|p| p["faces"].as_u64())
        .unwrap();
    // Three layers over (at least) every ground face.
    assert!(
        cells(&grounded) >= cells(&plain) + 3 * (ground_faces - 2),
        "{grounded}"
    );
    let first = &grounded["boundary_layer"]["first_height"];
    assert!(first["within_5pct"].as_f64().unwrap() > 0.95, "{first}");
}

#[test]
fn layer_options_are_checked() {
    let tmp = scratch("layers");
    let d = tmp.path();
    let png = box_png(d);
    let out = d.join("out");
    let (p, o) = (png.to_str().unwrap(), out.to_str().unwrap());
    assert_refused(
        &[
            "mesh",
            p,
            "--pixel-size",
            "0.1",
            "--first-height",
            "0.01",
            "--layers",
            "0",
            "--out",
            o,
        ],
        &out,
        "layers",
    );
    assert_refused(
        &[
            "mesh",
            p,
            "--pixel-size",
            "0.1",
            "--layers",
            "5",
            "--out",
            o,
        ],
        &out,
        "first-height",
    );
    assert_refused(
        &[
            "mesh",
            p,
            "--pixel-size",
            "0.1",
            "--first-height",
            "-0.01",
            "--out",
            o,
        ],
        &out,
        "first_height",
    );
    // A y+ target needs the sizing inputs of a case, and a positive value.
    assert_refused(
        &[
            "mesh",
            p,
            "--pixel-size",
            "0.1",
            "--yplus",
            "30",
            "--out",
            o,
        ],
        &out,
        "boundary_layer.",
    );
    assert_refused(
        &[
            "mesh",
            "cases/reichstag/case.toml",
            "--yplus",
            "-1",
            "--out",
            o,
        ],
        &out,
        "yplus must be greater than zero",
    );
    // A first layer far thicker than the cells it would displace.
    assert_refused(
        &[
            "mesh",
            p,
            "--pixel-size",
            "0.1",
            "--first-height",
            "5",
            "--layers",
            "3",
            "--out",
            o,
        ],
        &out,
        "do not fit",
    );
}

#[test]
fn a_case_with_layers_reports_them() {
    let tmp = scratch("with-layers");
    let d = tmp.path();
    let case = box_case(
        d,
        "case.toml",
        "[boundary_layer]\nfirst_height = 0.01\nlayers = 3\ngrowth = 1.2\n",
    );
    let out = d.join("out");
    let (code, err) = mesh_case(&case, &out, &["--formats", "vtu"]);
    assert_eq!(code, 0, "{err}");
    let r = report_in(&out);
    let bl = &r["boundary_layer"];
    assert_eq!(bl["layers"], 3);
    assert!((bl["first_height"]["target"].as_f64().unwrap() - 0.01).abs() < 1e-15);
    // 39 wall faces on this small block.
    assert!(
        bl["first_height"]["within_5pct"].as_f64().unwrap() > 0.8,
        "{bl}"
    );
    // Layer tops at 0.01, 0.022, 0.0364 m.
    assert!((bl["total_thickness"].as_f64().unwrap() - 0.0364).abs() < 1e-12);
    // Every stack fits: one attempt, nothing compressed or left poor.
    let count = |k: &str| bl[k].as_u64().unwrap_or_else(|| panic!("{k} in {bl}"));
    let counts = [
        "attempts",
        "compressed_points",
        "unresolved_points",
        "restacked_attempts",
    ];
    assert_eq!(counts.map(count), [1, 0, 0, 0], "{bl}");
}

/// The rebuild without spread chamfers (the layered mesh's worst quad below
/// `retry_below_quality`, near a spread chamfer) derives the field again
/// from the drawing: with the bound raised to 0.95 the Reichstag at 1.05 m
/// cells takes that path, and the rebuilt mesh must come out.
#[test]
fn the_rebuild_without_spread_chamfers_runs_and_is_reported() {
    let tmp = scratch("chamfer-rebuild");
    let d = tmp.path();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/reichstag");
    let text = std::fs::read_to_string(root.join("case.toml")).unwrap();
    let drawing = root.join("drawing.png");
    let text = text
        .replace(
            "image = \"drawing.png\"",
            &format!("image = {:?}", drawing.to_str().unwrap()),
        )
        .replace("[mesh]\n", "[mesh]\nretry_below_quality = 0.95\n");
    assert!(text.contains("retry_below_quality") && text.contains(drawing.to_str().unwrap()));
    let case = d.join("case.toml");
    std::fs::write(&case, text).unwrap();
    let out = d.join("out");
    let (code, err) = archmesh(&[
        "mesh",
        case.to_str().unwrap(),
        "--cell-size",
        "1.05",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--formats",
        "vtu",
    ]);
    assert_eq!(code, 0, "{err}");
    let r = report_in(&out);
    let retries = r["stages"]["retries"].to_string();
    assert!(
        retries.contains("without spreading them it is"),
        "the rebuild did not run or failed: {retries}"
    );
    assert_eq!(r["inverted_cells"], 0);
}

#[test]
fn the_paper_mode_runs_from_the_case_file_and_the_flag() {
    let tmp = scratch("paper-layers");
    let d = tmp.path();
    let case = box_case(
        d,
        "case.toml",
        "[boundary_layer]\npaper_steps = [[60, 0.01], [60, 0.02]]\n",
    );
    let out = d.join("out");
    let run = |extra: &[&str]| {
        let args = [&["--formats", "vtu"], extra].concat();
        let (code, err) = mesh_case(&case, &out, &args);
        assert_eq!(code, 0, "{err}");
        let r = report_in(&out);
        r["boundary_layer"].clone()
    };
    let bl = run(&[]);
    assert_eq!(bl["layers"], 2);
    let steps = bl["paper_steps"].as_array().expect("paper_steps reported");
    assert_eq!(steps.len(), 2);
    assert_eq!(steps[0]["steps"], 60);
    assert!(steps[0]["mean"].as_f64().unwrap() > 0.0, "{bl}");
    // The flag replaces the case's steps: one layer.
    let bl = run(&["--paper-steps", "40:0.01"]);
    assert_eq!(bl["layers"], 1);
    assert_eq!(bl["paper_steps"][0]["steps"], 40);
    // Refusals name the value or key, and write nothing.
    let fresh = d.join("refused");
    let o = fresh.to_str().unwrap();
    let c = case.to_str().unwrap();
    assert_refused(
        &["mesh", c, "--out", o, "--paper-steps", "600"],
        &fresh,
        "STEPS:SIZE",
    );
    assert_refused(
        &["mesh", c, "--out", o, "--paper-steps", "600:2"],
        &fresh,
        "paper_steps[0]",
    );
    assert_refused(
        &["mesh", c, "--out", o, "--layers", "3"],
        &fresh,
        "boundary_layer.layers",
    );
    assert_refused(
        &["mesh", c, "--out", o, "--growth", "1.2"],
        &fresh,
        "option `growth`: is for the direct mode",
    );
    let with_growth = box_case(
        d,
        "growth.toml",
        "[boundary_layer]\npaper_steps = [[60, 0.01]]\ngrowth = 1.2\n",
    );
    assert_refused(
        &["mesh", with_growth.to_str().unwrap(), "--out", o],
        &fresh,
        "option `boundary_layer.growth`",
    );
    // The flag replaces a direct-mode table: its layers and growth stand
    // aside (one step here, though the table asks for 3 layers).
    let direct = box_case(
        d,
        "direct.toml",
        "[boundary_layer]\nfirst_height = 0.01\nlayers = 3\ngrowth = 1.2\n",
    );
    let (code, err) = mesh_case(
        &direct,
        &out,
        &["--formats", "vtu", "--paper-steps", "40:0.01"],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(report_in(&out)["boundary_layer"]["layers"], 1);
}

#[test]
fn output_is_byte_identical_at_one_and_two_threads() {
    let tmp = scratch("threads");
    let d = tmp.path();
    let png = d.join("blob.png");
    write_png(&png, |x, y| {
        if (x as i32 - 40).pow(2) + (y as i32 - 35).pow(2) < 300 || y > 52 {
            0
        } else {
            255
        }
    });
    let mut outputs = Vec::new();
    for (threads, name) in [("1", "a"), ("2", "b"), ("2", "c")] {
        let out = d.join(name);
        let status = Command::new(env!("CARGO_BIN_EXE_archmesh"))
            .args([
                "mesh",
                png.to_str().unwrap(),
                "--pixel-size",
                "0.05",
                "--first-height",
                "0.005",
                "--layers",
                "3",
                "--out",
                out.to_str().unwrap(),
                "--quiet",
                "--fluent-binary",
            ])
            .env("RAYON_NUM_THREADS", threads)
            .status()
            .unwrap();
        assert!(status.success());
        outputs.push(out);
    }
    for f in [
        "mesh.msh",
        "mesh_binary.msh",
        "mesh.vtu",
        "boundary.vtu",
        "openfoam/constant/polyMesh/points",
        "openfoam/constant/polyMesh/faces",
        "openfoam/constant/polyMesh/owner",
        "openfoam/constant/polyMesh/neighbour",
        "openfoam/constant/polyMesh/boundary",
        "preview.png",
    ] {
        let a = std::fs::read(outputs[0].join(f)).unwrap();
        for o in &outputs[1..] {
            assert!(
                a == std::fs::read(o.join(f)).unwrap(),
                "{f} differs between runs or thread counts"
            );
        }
    }
}

#[test]
fn openfoam_case_and_extension_settings_are_checked() {
    let tmp = scratch("foam-case");
    let d = tmp.path();
    let out = d.join("out");
    let case = |name: &str, body: &str| box_case(d, name, body);
    let run = |p: &Path, extra: &[&str], needle: &str| {
        let mut args = vec!["mesh", p.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        assert_refused(&args, &out, needle);
    };
    let no_speed = case("a.toml", "[openfoam]\nkinematic_viscosity = 1e-5\n");
    run(&no_speed, &["--openfoam-case"], "openfoam.inlet_velocity");
    let solver = case(
        "b.toml",
        "[openfoam]\nsolver = \"icoFoam\"\ninlet_velocity = 1.0\nkinematic_viscosity = 1e-5\n",
    );
    run(&solver, &["--openfoam-case"], "openfoam.solver");
    let formats = case(
        "c.toml",
        "[openfoam]\ninlet_velocity = 1.0\nkinematic_viscosity = 1e-5\n",
    );
    run(
        &formats,
        &["--openfoam-case", "--formats", "msh"],
        "openfoam-case",
    );
    // A wall temperature on a patch that is not a wall: refused after
    // meshing, and still nothing written.
    let hot = case(
        "d.toml",
        "[openfoam]\nsolver = \"buoyantBoussinesqSimpleFoam\"\nkinematic_viscosity = 1e-5\nwall_temperatures = { inlet = 310.0 }\n",
    );
    run(&hot, &["--openfoam-case"], "not a wall patch");
    let extent = case("e.toml", "[extension]\nupstream = \"5 metres\"\n");
    run(&extent, &[], "extension.upstream");
    let ground = case("f.toml", "[extension]\nbelow = 10.0\n");
    run(&ground, &[], "extension.below");
    let encoding = case("g.toml", "[output]\nfoam_format = \"hex\"\n");
    run(&encoding, &[], "output.foam_format");
    // polyMesh settings beside formats that leave foam out would go unused.
    let plain = case("h.toml", "");
    run(
        &plain,
        &["--formats", "vtu", "--foam-format", "ascii"],
        "option `foam-format`: is for the OpenFOAM polyMesh",
    );
    let vtu_only = case("i.toml", "[output]\nformats = [\"vtu\"]\nextrusion = 0.5\n");
    run(&vtu_only, &[], "option `output.extrusion`");
    // An image has no flow settings to write an OpenFOAM case from.
    let png = d.join("box.png");
    let o = out.to_str().unwrap();
    assert_refused(
        &[
            "mesh",
            png.to_str().unwrap(),
            "--pixel-size",
            "0.1",
            "--out",
            o,
            "--openfoam-case",
        ],
        &out,
        "option `openfoam-case`: needs a case file",
    );
    // Values a case would be written with, inf and 309-digit numbers
    // among them: refused with their keys.
    let wind = "[openfoam]\ninlet_velocity = 4.0\nkinematic_viscosity = 1.5e-5\n";
    for (k, (extra, needle)) in [
        (
            "turbulence_intensity = 20.0",
            "turbulence_intensity = 20 is a fraction",
        ),
        ("turbulence_intensity = 1e-200", "the inlet's k comes to"),
        ("length_scale = 1e308", "the inlet's epsilon comes to 0"),
    ]
    .into_iter()
    .enumerate()
    {
        let p = case(&format!("w{k}.toml"), &format!("{wind}{extra}\n"));
        run(&p, &["--openfoam-case"], needle);
    }
    let fast = case(
        "v.toml",
        "[openfoam]\ninlet_velocity = 1e308\nkinematic_viscosity = 1.5e-5\n",
    );
    run(
        &fast,
        &["--openfoam-case"],
        "openfoam.inlet_velocity`: 1e308 m/s is more than 1e3 m/s",
    );
    let thick = case("x.toml", "[output]\nextrusion = 1e308\n");
    run(&thick, &[], "output.extrusion");
    // Refused after meshing (it is measured against the domain), nothing
    // written; checkMesh fails the Reichstag's slab at 1e-20 m.
    let thin = case("t.toml", "[output]\nextrusion = 1e-20\n");
    run(&thin, &[], "output.extrusion`: 1e-20 m is too thin");
    let hot = "[openfoam]\nsolver = \"buoyantBoussinesqSimpleFoam\"\nkinematic_viscosity = 1e-5\n";
    let beta = case(
        "y.toml",
        &format!("{hot}wall_temperatures = {{ wall = 310.0 }}\nbeta = 1e308\n"),
    );
    run(&beta, &["--openfoam-case"], "openfoam.beta");
    let sun = case(
        "z.toml",
        &format!("{hot}wall_temperatures = {{ wall = 1e308 }}\n"),
    );
    run(
        &sun,
        &["--openfoam-case"],
        "openfoam.wall_temperatures.wall",
    );
    let kind = case("t.toml", "[extension]\nupstream = true\n");
    run(
        &kind,
        &[],
        "key `extension.upstream`: give metres (a number, e.g. 200.0) or building heights",
    );
    let nothing = d.join("empty_image.toml");
    std::fs::write(&nothing, "image = \"\"\npixel_size = 0.1\n").unwrap();
    run(&nothing, &[], "key `image` is missing or blank");
    std::fs::write(&nothing, "image = \"  \"\npixel_size = 0.1\n").unwrap();
    run(&nothing, &[], "key `image` is missing or blank");
}

/// The `format` entry of a polyMesh file's header.
fn foam_format_of(file: &Path) -> String {
    let bytes = std::fs::read(file).unwrap();
    let head = String::from_utf8_lossy(&bytes[..bytes.len().min(600)]).into_owned();
    head.lines()
        .find_map(|l| l.trim().strip_prefix("format"))
        .map(|v| v.trim().trim_end_matches(';').to_string())
        .unwrap_or_default()
}

#[test]
fn the_polymesh_is_binary_unless_ascii_is_asked_for() {
    let tmp = scratch("foam-format");
    let d = tmp.path();
    let png = box_png(d);
    let poly = |out: &Path, name: &str| out.join("openfoam/constant/polyMesh").join(name);
    let mesh = |out: &Path, extra: &[&str]| {
        let (code, err) = mesh_image(&png, "0.1", out, extra);
        assert_eq!(code, 0, "{err}");
    };
    let (binary, ascii) = (d.join("binary"), d.join("ascii"));
    mesh(&binary, &[]);
    mesh(&ascii, &["--foam-format", "ascii"]);
    for name in ["points", "faces", "owner", "neighbour"] {
        assert_eq!(foam_format_of(&poly(&binary, name)), "binary", "{name}");
        assert_eq!(foam_format_of(&poly(&ascii, name)), "ascii", "{name}");
    }
    // The dictionary is text either way, and the same.
    assert_eq!(
        std::fs::read(poly(&binary, "boundary")).unwrap(),
        std::fs::read(poly(&ascii, "boundary")).unwrap()
    );
    let case = box_case(d, "ascii.toml", "[output]\nfoam_format = \"ascii\"\n");
    let from_case = d.join("from_case");
    let (code, err) = mesh_case(&case, &from_case, &[]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(foam_format_of(&poly(&from_case, "faces")), "ascii");
}

#[test]
fn the_runnable_case_has_fields_for_every_patch() {
    let tmp = scratch("foam-fields");
    let d = tmp.path();
    let case = box_case(
        d,
        "case.toml",
        "[openfoam]\ninlet_velocity = 4.0\nkinematic_viscosity = 1.5e-5\niterations = 250\n[extension]\n",
    );
    let out = d.join("out");
    let (code, err) = mesh_case(&case, &out, &["--openfoam-case"]);
    assert_eq!(code, 0, "{err}");
    let foam = out.join("openfoam");
    let control = std::fs::read_to_string(foam.join("system/controlDict")).unwrap();
    assert!(control.contains("application     simpleFoam;"), "{control}");
    assert!(control.contains("endTime         250;"), "{control}");
    let boundary = std::fs::read_to_string(foam.join("constant/polyMesh/boundary")).unwrap();
    for field in ["U", "p", "k", "epsilon", "nut"] {
        let text = std::fs::read_to_string(foam.join("0").join(field)).unwrap();
        for patch in ["inlet", "outlet", "ground", "top", "wall", "frontAndBack"] {
            assert!(boundary.contains(patch), "{patch} in boundary");
            assert!(
                text.contains(&format!("    {patch}\n")),
                "{field} lacks {patch}"
            );
        }
    }
    let k = std::fs::read_to_string(foam.join("0/k")).unwrap();
    // k = 1.5 (4 · 0.2)² = 0.96 at the inlet; the wall has its function.
    assert!(k.contains("type fixedValue; value uniform 0.96"), "{k}");
    assert!(k.contains("kqRWallFunction"), "{k}");
    let r = report_in(&out);
    assert!(
        r["extension"]["domain"][0].as_f64().unwrap() < 0.0,
        "{}",
        r["extension"]
    );
}

#[test]
fn a_run_estimated_too_large_is_refused_before_meshing() {
    let tmp = scratch("max-cells");
    let d = tmp.path();
    let png = box_png(d);
    let out = d.join("out");
    assert_refused(
        &[
            "mesh",
            png.to_str().unwrap(),
            "--pixel-size",
            "0.1",
            "--max-cells",
            "100",
            "--out",
            out.to_str().unwrap(),
        ],
        &out,
        "max_cells",
    );
    // The estimate is within 10 % of what is meshed.
    let (code, err) = archmesh(&[
        "mesh",
        png.to_str().unwrap(),
        "--pixel-size",
        "0.1",
        "--max-cells",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    let estimate: f64 = err
        .split("about ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .expect("an estimate in the message");
    let (code, err) = archmesh(&[
        "mesh",
        png.to_str().unwrap(),
        "--pixel-size",
        "0.1",
        "--quiet",
        "--formats",
        "vtu",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let r = report_in(&out);
    let cells = r["cells"].as_f64().unwrap();
    assert!(
        (estimate - cells).abs() <= 0.1 * cells,
        "estimate {estimate}, meshed {cells}"
    );
}

/// Layer cells count towards `max_cells` without an extension too: the
/// refusal comes before the layers are made, and its count (a floor) is
/// within a tenth of what is meshed.
#[test]
fn boundary_layers_count_towards_max_cells() {
    let tmp = scratch("max-cells-layers");
    let d = tmp.path();
    let png = box_png(d);
    let out = d.join("out");
    let args = |max: &str| -> Vec<String> {
        let mut a: Vec<String> = ["mesh", png.to_str().unwrap(), "--pixel-size", "0.1"]
            .map(String::from)
            .to_vec();
        a.extend(
            [
                "--no-extend",
                "--first-height",
                "0.002",
                "--layers",
                "40",
                "--growth",
                "1",
            ]
            .map(String::from),
        );
        a.extend(["--quiet", "--max-cells", max, "--out"].map(String::from));
        a.push(out.to_str().unwrap().into());
        a
    };
    let run = |max: &str| {
        let a = args(max);
        let refs: Vec<&str> = a.iter().map(String::as_str).collect();
        archmesh(&refs)
    };
    let (code, err) = run("20000000");
    assert_eq!(code, 0, "{err}");
    let cells = report_in(&out)["cells"].as_u64().unwrap();
    std::fs::remove_dir_all(&out).unwrap();
    let (code, err) = run(&(cells - 1).to_string());
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("max_cells") && err.contains("boundary layers"),
        "{err}"
    );
    assert!(!out.exists(), "{err}");
    let floor: u64 = err
        .split("at least ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .expect("a count in the message");
    assert!(
        floor <= cells && floor as f64 >= 0.9 * cells as f64,
        "{floor} of {cells}"
    );
}

/// Every file under `dir`, recursively.
fn files_under(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for p in entries.flatten().map(|e| e.path()) {
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out
}

fn is_staging(p: &Path) -> bool {
    p.to_string_lossy().ends_with(".tmp")
}

/// Every file under `dir` with a final name (not a staging `.…tmp`), by
/// path relative to `dir`, with its bytes.
fn final_files(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    files_under(dir)
        .into_iter()
        .filter(|p| !is_staging(p))
        .map(|p| {
            let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
            (rel, std::fs::read(&p).unwrap())
        })
        .collect()
}

/// A mesh file is being staged: a temporary file other than the preview's
/// (staged at the preview stage, well before the mesh files).
fn has_staging_file(dir: &Path) -> bool {
    files_under(dir).iter().any(|p| {
        let preview = p
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with(".preview.png."));
        is_staging(p) && !preview
    })
}

#[test]
fn killing_a_run_leaves_previous_or_complete_files_only() {
    let tmp = scratch("crash");
    let d = tmp.path();
    let png = box_png(d);
    let args = |out: &Path, levels: &str| -> Vec<String> {
        [
            "mesh",
            png.to_str().unwrap(),
            "--pixel-size",
            "0.1",
            "--cell-size",
            "0.05",
            "--refine-levels",
            levels,
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]
        .map(String::from)
        .to_vec()
    };
    // Version A in `live`, version B (another mesh) in `other`.
    let live = d.join("live");
    let other = d.join("other");
    for (out, levels) in [(&live, "2"), (&other, "1")] {
        let a: Vec<String> = args(out, levels);
        let refs: Vec<&str> = a.iter().map(String::as_str).collect();
        assert_eq!(archmesh(&refs).0, 0);
    }
    let old = final_files(&live);
    let new = final_files(&other);
    assert!(old.len() >= 8 && old.keys().eq(new.keys()));
    // Kill once while files are being staged, once while they are renamed.
    for phase in ["staging", "renaming"] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_archmesh"))
            .args(args(&live, "1"))
            .spawn()
            .expect("runs");
        let started = std::time::Instant::now();
        loop {
            let hit = match phase {
                "staging" => has_staging_file(&live),
                _ => final_files(&live)
                    .iter()
                    .any(|(k, v)| old.get(k) != Some(v)),
            };
            if hit || child.try_wait().unwrap().is_some() || started.elapsed().as_secs() > 60 {
                break;
            }
            std::thread::sleep(std::time::Duration::from_micros(200));
        }
        let running = child.try_wait().unwrap().is_none();
        let _ = child.kill();
        let _ = child.wait();
        // Staging takes long enough to be caught every time; the renames
        // are microseconds apart, so that kill is best effort.
        assert!(
            running || phase == "renaming",
            "{phase}: the run ended before the kill"
        );
        for (name, bytes) in final_files(&live) {
            // report.json holds timings, so a complete new one is any that
            // parses; every other output is deterministic.
            let complete_report = name == "report.json"
                && serde_json::from_slice::<serde_json::Value>(&bytes).is_ok();
            assert!(
                old.get(&name) == Some(&bytes) || new.get(&name) == Some(&bytes) || complete_report,
                "{phase}: {name} is neither the previous nor a complete new file"
            );
        }
        // Back to version A for the next phase.
        let a: Vec<String> = args(&live, "2");
        let refs: Vec<&str> = a.iter().map(String::as_str).collect();
        assert_eq!(archmesh(&refs).0, 0);
        // The killed run could not clean up; this run removed what it left.
        let left: Vec<PathBuf> = files_under(&live)
            .into_iter()
            .filter(|p| is_staging(p))
            .collect();
        assert!(left.is_empty(), "{phase}: left behind {left:?}");
    }
}

/// Ctrl-C (SIGINT), SIGTERM or SIGHUP while the files are staged removes
/// them, and the directories the run made, and exits 130 with one line; a
/// previous run's files stay as they were.
#[cfg(unix)]
#[test]
fn an_interrupted_run_removes_its_temporary_files() {
    let tmp = scratch("interrupt");
    let d = tmp.path();
    let png = box_png(d);
    let args = |out: &Path| -> Vec<String> {
        let mut a: Vec<String> = ["mesh", png.to_str().unwrap(), "--pixel-size", "0.1"]
            .map(String::from)
            .to_vec();
        a.extend(["--cell-size", "0.05", "--refine-levels", "1", "--out"].map(String::from));
        a.push(out.to_str().unwrap().into());
        a
    };
    let kept = d.join("kept");
    let a = args(&kept);
    let refs: Vec<&str> = a.iter().map(String::as_str).collect();
    assert_eq!(archmesh(&refs).0, 0);
    let mut before = final_files(&kept);
    for (signal, out) in [
        ("INT", d.join("fresh/nested")),
        ("TERM", kept.clone()),
        ("HUP", kept.clone()),
    ] {
        // A signal that lands in the commit or after it finds nothing to
        // remove, and the files are complete: that is retried (the window
        // is the few milliseconds of writing).
        let mut interrupted = None;
        for _ in 0..10 {
            let mut child = Command::new(env!("CARGO_BIN_EXE_archmesh"))
                .args(args(&out))
                .stderr(std::process::Stdio::piped())
                .spawn()
                .expect("runs");
            let started = std::time::Instant::now();
            while !has_staging_file(&out) && child.try_wait().unwrap().is_none() {
                assert!(
                    started.elapsed().as_secs() < 60,
                    "{signal}: no staging seen"
                );
                std::thread::sleep(std::time::Duration::from_micros(200));
            }
            let sent = Command::new("kill")
                .args([format!("-{signal}"), child.id().to_string()])
                .status()
                .expect("kill runs");
            let done = child.wait_with_output().expect("waits");
            let err = String::from_utf8_lossy(&done.stderr).into_owned();
            let left: Vec<PathBuf> = files_under(d)
                .into_iter()
                .filter(|p| is_staging(p))
                .collect();
            assert!(left.is_empty(), "{signal}: left behind {left:?}");
            if sent.success() && err.contains("the files being written were removed") {
                assert_eq!(done.status.code(), Some(130), "{signal}: {err}");
                interrupted = Some(err);
                break;
            }
            // Or it came after the commit (130, saying the files are
            // complete) or after the run's end (0).
            let late = done.status.code() == Some(130)
                && err.contains("interrupted after the files were written; they are complete");
            assert!(
                late || done.status.code() == Some(0),
                "{signal}: {:?} {err}",
                done.status.code()
            );
            // Complete: start again from what it wrote.
            let _ = std::fs::remove_dir_all(d.join("fresh"));
            before = final_files(&kept);
        }
        let err = interrupted.unwrap_or_else(|| panic!("{signal}: 10 runs ended before it"));
        assert_eq!(err.lines().count(), 1, "{signal}: {err}");
        assert!(err.contains("interrupted"), "{signal}: {err}");
        assert!(
            !d.join("fresh").exists(),
            "{signal}: the directories made stay"
        );
        let after = final_files(&kept);
        let changed: Vec<&String> = after
            .keys()
            .chain(before.keys())
            .filter(|k| after.get(*k) != before.get(*k))
            .collect();
        assert!(
            changed.is_empty(),
            "{signal}: the previous run's files changed: {changed:?}"
        );
    }
}

/// `[output] require_solver_checks` is read: a sound mesh passes its gate
/// (exit 0, report.json's solver checks clear, and the summary on the
/// terminal gives them), and a value of the wrong type is a one-line error
/// naming the key.
#[test]
fn the_solver_checks_gate_is_a_case_key() {
    let tmp = scratch("solver-gate");
    let d = tmp.path();
    let case = box_case(d, "gate.toml", "[output]\nrequire_solver_checks = true\n");
    let out = d.join("out");
    let (code, err) = mesh_case(&case, &out, &[]);
    assert_eq!(code, 0, "{err}");
    let checks = &report_in(&out)["solver_checks"];
    assert!(checks["openfoam"]["skewness_max"].as_f64().unwrap() < 4.0);
    assert!(checks["fluent"]["orthogonal_quality_min"].as_f64().unwrap() > 0.01);
    // Not quiet, the summary says what checkMesh will print, report.json's
    // figures rounded.
    let loud = Command::new(env!("CARGO_BIN_EXE_archmesh"))
        .args(["mesh", case.to_str().unwrap(), "--out"])
        .arg(d.join("loud"))
        .output()
        .expect("runs");
    let stdout = String::from_utf8_lossy(&loud.stdout);
    let skew = checks["openfoam"]["skewness_max"].as_f64().unwrap();
    assert!(
        stdout.contains("checkMesh will see non-orthogonality max ")
            && stdout.contains(&format!("skewness max {skew:.2}")),
        "{stdout}"
    );
    let bad = box_case(d, "bad.toml", "[output]\nrequire_solver_checks = \"yes\"\n");
    let (code, err) = mesh_case(&bad, &d.join("bad"), &[]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("require_solver_checks"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
}

/// `mesh.vtu` holds the solver checks cell by cell, and their extremes are
/// report.json's figures: the largest non-orthogonality, skewness and
/// aspect ratio, the smallest orthogonal quality (checkMesh's own fields
/// are compared with them cell for cell in scripts/check_openfoam.py).
#[test]
fn mesh_vtu_holds_the_solver_checks_cell_by_cell() {
    use vtkio::model::{Attribute, DataSet, Piece};
    let tmp = scratch("solver-cells");
    let d = tmp.path();
    let case = box_case(d, "box.toml", "");
    let out = d.join("out");
    let (code, err) = mesh_case(&case, &out, &[]);
    assert_eq!(code, 0, "{err}");
    let vtk = vtkio::Vtk::import(out.join("mesh.vtu")).expect("mesh.vtu parses");
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        panic!("an unstructured grid")
    };
    let Some(Piece::Inline(piece)) = pieces.into_iter().next() else {
        panic!("one inline piece")
    };
    let column = |name: &str| -> Vec<f64> {
        piece
            .data
            .cell
            .iter()
            .find_map(|a| match a {
                Attribute::DataArray(d) if d.name == name => d.data.clone().cast_into::<f64>(),
                _ => None,
            })
            .unwrap_or_else(|| panic!("mesh.vtu has no {name}"))
    };
    let report = report_in(&out);
    let checks = &report["solver_checks"];
    let figure = |solver: &str, key: &str| checks[solver][key].as_f64().unwrap();
    let largest = |v: Vec<f64>| v.into_iter().fold(f64::NEG_INFINITY, f64::max);
    let cells = report["cells"].as_u64().unwrap() as usize;
    for (name, extreme, want) in [
        (
            "checkmesh_non_orthogonality",
            largest(column("checkmesh_non_orthogonality")),
            figure("openfoam", "non_orthogonality_max_deg"),
        ),
        (
            "checkmesh_skewness",
            largest(column("checkmesh_skewness")),
            figure("openfoam", "skewness_max"),
        ),
        (
            "checkmesh_aspect_ratio",
            largest(column("checkmesh_aspect_ratio")),
            figure("openfoam", "aspect_ratio_max"),
        ),
        (
            "fluent_orthogonal_quality",
            -largest(
                column("fluent_orthogonal_quality")
                    .iter()
                    .map(|q| -q)
                    .collect(),
            ),
            figure("fluent", "orthogonal_quality_min"),
        ),
    ] {
        assert_eq!(column(name).len(), cells, "{name}");
        approx::assert_relative_eq!(extreme, want, max_relative = 1e-14);
    }
    assert!(
        figure("openfoam", "non_orthogonality_max_deg") > 1.0,
        "a mesh with leaning faces"
    );
}

/// Two drawings whose names differ only in bytes that are not UTF-8 are
/// written to two folders (a lossy name gave both `out/a\u{fffd}`).
#[test]
fn names_that_are_not_utf8_keep_their_own_output_folders() {
    use std::os::unix::ffi::OsStrExt;
    let dir = scratch("non-utf8");
    let d = dir.path();
    let png = box_png(d);
    let names: Vec<&std::ffi::OsStr> = [b"a\xff".as_slice(), b"a\xfe"]
        .into_iter()
        .map(std::ffi::OsStr::from_bytes)
        .collect();
    for name in &names {
        let mut file = name.to_os_string();
        file.push(".png");
        std::fs::copy(&png, d.join(&file)).unwrap();
        let run = Command::new(env!("CARGO_BIN_EXE_archmesh"))
            .arg("mesh")
            .arg(&file)
            .args(["--pixel-size", "0.1", "--quiet", "--formats", "vtu"])
            .current_dir(d)
            .output()
            .expect("runs");
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
    }
    for name in names {
        assert!(
            d.join("out").join(name).join("mesh.vtu").is_file(),
            "{name:?}"
        );
    }
    assert_eq!(std::fs::read_dir(d.join("out")).unwrap().count(), 2);
}

#[test]
fn a_case_in_the_current_folder_is_named_after_it() {
    let dir = scratch("bare-name");
    let folder = dir.path().join("tower");
    std::fs::create_dir(&folder).unwrap();
    box_case(&folder, "case.toml", "");
    for (given, name) in [("case.toml", "tower"), ("./case.toml", "tower")] {
        let out = folder.join("out");
        let _ = std::fs::remove_dir_all(&out);
        let run = Command::new(env!("CARGO_BIN_EXE_archmesh"))
            .args(["mesh", given, "--quiet", "--formats", "vtu"])
            .current_dir(&folder)
            .output()
            .expect("runs");
        assert!(
            run.status.success(),
            "{given}: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        assert!(
            out.join(name).join("mesh.vtu").is_file(),
            "{given}: not in out/{name}"
        );
        assert_eq!(
            report_in(&out.join(name))["title"],
            name,
            "{given}: the title"
        );
    }
}

/// An output directory that is a file is refused before meshing, and so is
/// one where the run would write its preview over the drawing itself.
#[test]
fn an_output_that_is_a_file_or_the_drawing_is_refused() {
    let dir = scratch("clobber");
    let d = dir.path();
    let file = d.join("afile");
    std::fs::write(&file, b"x").unwrap();
    let png = box_png(d);
    let (code, err) = mesh_image(&png, "0.1", &file, &[]);
    assert_eq!(code, 1, "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("afile: cannot write (it is a file"), "{err}");
    assert_eq!(std::fs::read(&file).unwrap(), b"x");
    let drawing = d.join("preview.png");
    std::fs::copy(&png, &drawing).unwrap();
    let before = std::fs::read(&drawing).unwrap();
    let (code, err) = mesh_image(&drawing, "0.1", d, &[]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("would write over the drawing"), "{err}");
    assert_eq!(
        std::fs::read(&drawing).unwrap(),
        before,
        "the drawing is kept"
    );
    assert!(!d.join("mesh.vtu").exists(), "nothing written");
    // What blocks the way is named, not met with "File exists": an --out
    // that is a link to nothing, a file where openfoam/ must go.
    let dangling = d.join("dangling");
    std::os::unix::fs::symlink(d.join("gone"), &dangling).unwrap();
    let (code, err) = mesh_image(&png, "0.1", &dangling.join("run"), &[]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("dangling: cannot write (a symbolic link to") && !err.contains("File exists"),
        "{err}"
    );
    assert!(!d.join("gone").exists());
    let out = d.join("blocked");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("openfoam"), b"x").unwrap();
    let (code, err) = mesh_image(&png, "0.1", &out, &[]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("blocked/openfoam: cannot write (a file where the run needs a directory"),
        "{err}"
    );
    let left: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, ["openfoam"], "nothing else written");
}

/// A directory where a file of the run goes stops the run before any of
/// its files replaces an earlier one.
#[test]
fn a_directory_in_a_files_place_replaces_nothing() {
    let dir = scratch("dir-in-place");
    let d = dir.path();
    let png = box_png(d);
    let out = d.join("out");
    std::fs::create_dir_all(out.join("mesh.vtu/keep")).unwrap();
    std::fs::write(out.join("mesh.msh"), b"earlier").unwrap();
    let (code, err) = mesh_image(&png, "0.1", &out, &[]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("mesh.vtu: cannot write"), "{err}");
    assert_eq!(std::fs::read(out.join("mesh.msh")).unwrap(), b"earlier");
    let mut left: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(
        left,
        ["mesh.msh", "mesh.vtu"],
        "no file of the run, no staging file"
    );
}

/// Flag errors are one line that still says what is missing or wrong:
/// clap lists the missing arguments, and its tips, on lines below.
#[test]
fn flag_errors_keep_what_clap_lists_below_them() {
    for (args, needle) in [
        (&["mesh"][..], "not provided: <INPUT>"),
        (
            &["yplus"][..],
            "not provided: --velocity <VELOCITY>, --length <LENGTH>",
        ),
        (
            &["mesh", "x.png", "--layer", "3"][..],
            "tip: a similar argument exists: '--layers'",
        ),
        (
            &["mesh", "x.png", "--foam-format", "hex"][..],
            "[possible values: ascii, binary]",
        ),
        (&[][..], "give a command: mesh or yplus"),
        (
            &["-q", "mesh", "x.png", "-v"][..],
            "'--quiet' cannot be used with '--verbose'",
        ),
        (
            &["mesh", "x.png", "--formats", "vtu", "--formats", "msh"][..],
            "'--formats <FORMATS>' cannot be used multiple times",
        ),
        (
            &[
                "mesh",
                "x.png",
                "--paper-steps",
                "9:0.1",
                "--paper-steps",
                "9:0.1",
            ][..],
            "cannot be used multiple times",
        ),
    ] {
        let (code, err) = archmesh(args);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("archmesh: error: "), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("For more information"), "{args:?}: {err}");
    }
}

/// An INPUT that is a directory, or a file neither a case file nor an
/// image, is named as such, not met with a request for `--pixel-size`.
#[test]
fn an_input_of_the_wrong_kind_is_named() {
    let dir = scratch("kind");
    let d = dir.path();
    let case = box_case(d, "case.txt", "");
    for (input, needle) in [
        (
            d.to_path_buf(),
            "is a directory; give a case file (.toml) or a drawing",
        ),
        (
            case,
            "is neither a case file (a case file's name ends in .toml) nor an image",
        ),
    ] {
        let out = d.join("out");
        let (code, err) = archmesh(&[
            "mesh",
            input.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 1, "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.contains(&format!("{}: {needle}", input.display())),
            "{err}"
        );
        assert!(!out.exists());
    }
}

/// A first layer too thin for the wall cells is told to thicken: the
/// general advice (thinner layers, a smaller growth) collapses it further.
#[test]
fn a_first_layer_too_thin_is_told_to_thicken() {
    let dir = scratch("thin");
    let d = dir.path();
    let png = box_png(d);
    let out = d.join("out");
    let (code, err) = mesh_image(
        &png,
        "0.1",
        &out,
        &["--first-height", "1e-9", "--layers", "1"],
    );
    assert_eq!(code, 1, "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("the first layer (1.000e-9 m) is too thin for the wall cells it lines"),
        "{err}"
    );
    assert!(err.contains("thicken the first layer"), "{err}");
    assert!(!out.exists());
    let (code, err) = mesh_image(
        &png,
        "0.1",
        &out,
        &["--first-height", "1e-4", "--layers", "1"],
    );
    assert_eq!(
        code, 0,
        "a first layer a thousandth of the wall cells fits: {err}"
    );
}

/// Values that would be dropped without a word are refused (or, for
/// refinement levels the layers hold back, warned of).
#[test]
fn values_that_would_go_unused_are_refused_or_warned_of() {
    let dir = scratch("unused");
    let d = dir.path();
    let png = box_png(d);
    let out = d.join("out");
    let (code, err) = mesh_image(&png, "0.1", &out, &["--growth", "1.5"]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("option `growth`: needs a first-layer height"),
        "{err}"
    );
    for (name, body, needle) in [
        ("f.toml", "[output]\nformats = []\n", "option `formats`: is empty"),
        ("c.toml", "[field]\ncolor_tolerance = 20\n", "option `field.color_tolerance`: is set, but neither"),
        (
            "t.toml",
            "[boundary_layer]\nyplus = 30\nvelocity = 4.0\nlength = 8.0\ndensity = 1.2\nviscosity = 1.8e-5\ntemperature = 300\nlayers = 2\n",
            "option `boundary_layer.temperature`: is for fluid = \"air\"",
        ),
    ] {
        let case = box_case(d, name, body);
        let (code, err) = mesh_case(&case, &out, &[]);
        assert_eq!(code, 1, "{name}: {err}");
        assert!(err.contains(needle), "{name}: {err}");
        assert!(!out.exists(), "{name}");
    }
    let (code, err) = archmesh(&[
        "yplus",
        "--velocity",
        "4",
        "--length",
        "137",
        "--yplus",
        "30",
        "--density",
        "1.2",
        "--viscosity",
        "1.8e-5",
        "--temperature",
        "300",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("option `temperature`: is for --fluid air"),
        "{err}"
    );
    // Six levels asked for beside a stack that leaves room for fewer.
    let (code, err) = mesh_image(
        &png,
        "0.1",
        &out,
        &[
            "--first-height",
            "0.01",
            "--layers",
            "2",
            "--refine-levels",
            "6",
        ],
    );
    assert_eq!(code, 0, "{err}");
    let warnings = report_in(&out)["warnings"].to_string();
    assert!(
        warnings.contains("6 refinement levels asked for, "),
        "{warnings}"
    );
    assert!(
        warnings.contains(" made: the boundary-layer stack needs wall cells of at least"),
        "{warnings}"
    );
}

/// Standard output full: the mesh run's summary is for a person and the
/// files are written, so it succeeds; `yplus`'s result is its output, so it
/// fails in one line. Neither panics (exit 70).
#[test]
fn a_full_standard_output_is_no_panic() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        panic!("/dev/full is needed for this test (Linux)");
    };
    let dir = scratch("full");
    let png = box_png(dir.path());
    let out = dir.path().join("out");
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_archmesh"))
            .args(args)
            .stdout(full.try_clone().unwrap())
            .output()
            .expect("runs")
    };
    let mesh = run(&[
        "mesh",
        png.to_str().unwrap(),
        "--pixel-size",
        "0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        mesh.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&mesh.stderr)
    );
    assert!(out.join("mesh.vtu").is_file());
    let yplus = run(&[
        "yplus",
        "--velocity",
        "4",
        "--length",
        "137",
        "--yplus",
        "30",
        "--fluid",
        "air",
        "--temperature",
        "300",
    ]);
    let err = String::from_utf8_lossy(&yplus.stderr);
    assert_eq!(yplus.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("cannot write the result to standard output"),
        "{err}"
    );
}

/// A case file past 1 MiB is refused before it is read whole (a path to
/// /dev/zero, or a mesh given a .toml name, would be read until memory
/// ran out); one at the limit is read.
#[test]
fn a_case_file_too_large_for_one_is_refused() {
    let tmp = scratch("huge-case");
    let d = tmp.path();
    let at_limit = box_case(d, "limit.toml", "");
    let mut text = std::fs::read(&at_limit).unwrap();
    text.resize(archmesh::case::MAX_CASE_BYTES as usize - 1, b'#');
    text.push(b'\n');
    std::fs::write(&at_limit, &text).unwrap();
    let out = d.join("out");
    let (code, err) = mesh_case(&at_limit, &out, &["--formats", "vtu"]);
    assert_eq!(code, 0, "{err}");
    let past = d.join("past.toml");
    text.insert(text.len() - 1, b'#');
    std::fs::write(&past, &text).unwrap();
    let fresh = d.join("refused");
    assert_refused(
        &[
            "mesh",
            past.to_str().unwrap(),
            "--out",
            fresh.to_str().unwrap(),
        ],
        &fresh,
        "past.toml: is larger than 1024 kB",
    );
}
