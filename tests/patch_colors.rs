//! Colour-coded patches through the binary: a red stripe on a block's roof
//! names the roof's wall faces under it, and only those; a colour missing
//! from the drawing is refused; a colour that touches no wall is warned.
use archmesh::patch_colors::label_pixels;
use archmesh::patches::assign;
use archmesh::pipeline::mesh_image;
use archmesh::settings::{from_case_file, Overrides};
use std::path::Path;
use std::process::Command;

fn archmesh(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_archmesh"))
        .args(args)
        .output()
        .expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A fresh directory for one test, removed when the test ends.
fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("archmesh-colors-{name}-"))
        .tempdir()
        .expect("scratch dir")
}

/// 120 × 80 px at 0.1 m: a black block x 40–80 px, from the bottom up to
/// row 40 (4 m high), its roof row 40–41 red from x 50 to 70 px (2 m),
/// and a blue dot deep inside the block, touching no wall.
fn drawing(dir: &Path) {
    let img = image::RgbImage::from_fn(120, 80, |x, y| {
        let block = (40..80).contains(&x) && y >= 40;
        let roof_stripe = (50..70).contains(&x) && (40..42).contains(&y);
        let dot = (58..62).contains(&x) && (60..64).contains(&y);
        image::Rgb(if roof_stripe {
            [220, 20, 20]
        } else if dot {
            [20, 20, 220]
        } else if block {
            [0, 0, 0]
        } else {
            [255, 255, 255]
        })
    });
    img.save(dir.join("drawing.png")).unwrap();
}

fn case(dir: &Path, colors: &str) -> std::path::PathBuf {
    let p = dir.join("case.toml");
    std::fs::write(
        &p,
        format!("image = \"drawing.png\"\npixel_size = 0.1\n[patches]\nwall = {{ name = \"block\", type = \"wall\" }}\n{colors}"),
    )
    .unwrap();
    p
}

#[test]
fn a_red_stripe_names_the_roof_faces_under_it_and_only_those() {
    let tmp = scratch("stripe-faces");
    let d = tmp.path();
    drawing(d);
    let c = case(
        d,
        "[[patches.by_color]]\ncolor = [220, 20, 20]\nname = \"heater\"\ntype = \"wall\"\n",
    );
    let s = from_case_file(&c, Overrides::default()).expect("settings");
    let (core, img) = mesh_image(&s.image, &s.field, &s.core, &mut ()).expect("core mesh");
    let mesh = core.mesh;
    let labels =
        label_pixels(&img, &s.patches.by_color, s.field.pixel_size, &s.image).expect("labels");
    let a = assign(&mesh, &s.patches, Some(&labels));
    assert!(a.unused_colors.is_empty());
    let heater = a
        .patches
        .iter()
        .position(|p| p.name == "heater")
        .expect("heater") as u32;
    let mid = |k: usize| {
        let [p, q] = a.edges[k].map(|v| mesh.points[v as usize]);
        0.5 * (p + q)
    };
    let (mut on_stripe, mut heated) = (0, 0);
    for k in 0..a.edges.len() {
        let m = mid(k);
        // The roof is at y = 4 m (row 40 of 80 at 0.1 m), the stripe from
        // x = 5 to 7 m; a face is under it if its midpoint is.
        let roof = (m.y - 4.0).abs() < 0.05;
        if a.patch_of[k] == heater {
            heated += 1;
            assert!(roof && (4.95..=7.05).contains(&m.x), "heater face at {m}");
        } else if roof && (5.1..=6.9).contains(&m.x) {
            panic!("roof face at {m} under the stripe is not the heater's");
        }
        if roof && (5.1..=6.9).contains(&m.x) {
            on_stripe += 1;
        }
    }
    assert!(heated >= on_stripe && on_stripe > 0, "{heated} {on_stripe}");
}

#[test]
fn a_colour_not_in_the_drawing_is_refused() {
    let tmp = scratch("missing");
    let d = tmp.path();
    drawing(d);
    let c = case(
        d,
        "[[patches.by_color]]\ncolor = [220, 20, 20]\nname = \"heater\"\ntype = \"wall\"\n[[patches.by_color]]\ncolor = [0, 200, 0]\nname = \"window\"\ntype = \"wall\"\n",
    );
    let out = d.join("out");
    let (code, _, err) = archmesh(&["mesh", c.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("patches.by_color[1].color") && err.contains("window"),
        "{err}"
    );
    assert!(!out.exists() || std::fs::read_dir(&out).unwrap().next().is_none());
    // A colour whose every pixel an earlier entry takes is not "in no
    // pixel": the overlap is named.
    let c = case(
        d,
        "[[patches.by_color]]\ncolor = [200, 40, 40]\nname = \"warm\"\ntype = \"wall\"\n[[patches.by_color]]\ncolor = [220, 20, 20]\nname = \"heater\"\ntype = \"wall\"\n",
    );
    let (code, _, err) = archmesh(&["mesh", c.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("patches.by_color[1].color")
            && err.contains("patches.by_color[0] [200, 40, 40] (patch `warm`)")
            && err.contains("lower a tolerance"),
        "{err}"
    );
    // A bad tolerance is named too.
    let c = case(
        d,
        "[[patches.by_color]]\ncolor = [220, 20, 20]\nname = \"heater\"\ntype = \"wall\"\ntolerance = -1\n",
    );
    let (code, _, err) = archmesh(&["mesh", c.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("patches.by_color[0].tolerance"), "{err}");
}

#[test]
fn a_colour_touching_no_wall_is_warned() {
    let tmp = scratch("unused");
    let d = tmp.path();
    drawing(d);
    let c = case(
        d,
        "[[patches.by_color]]\ncolor = [20, 20, 220]\nname = \"window\"\ntype = \"wall\"\n",
    );
    let out = d.join("out");
    let (code, stdout, err) =
        archmesh(&["mesh", c.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("colour patch `window`"), "{stdout}");
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert!(r["patches"]
        .as_array()
        .unwrap()
        .iter()
        .all(|p| p["name"] != "window"));
}
