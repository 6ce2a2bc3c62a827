use archmesh::*;
use glam::DVec2;
fn dump(tag: &str, m: &mesh::QuadMesh, c: DVec2, r: f64, scale: f64) {
    println!("== {tag}");
    for (q, quad) in m.quads.iter().enumerate() {
        let p = m.corners(q);
        let cen = 0.25 * (p[0] + p[1] + p[2] + p[3]) * scale;
        if cen.distance(c) < r {
            let a = mesh::corner_areas(p);
            let bad = a.iter().any(|x| *x <= 0.0);
            println!("{q} {:?} {}", quad, if bad { "BAD" } else { "" });
            for (k, v) in quad.iter().enumerate() {
                println!(
                    "   {v} ({:.4}, {:.4}) tag {:?} area {:.3e}",
                    p[k].x * scale,
                    p[k].y * scale,
                    m.tags[*v as usize],
                    a[k]
                );
            }
        }
    }
}
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (cx, cy, cell): (f64, f64, f64) = (
        a[1].parse().unwrap(),
        a[2].parse().unwrap(),
        a[3].parse().unwrap(),
    );
    let opts = field::FieldOptions {
        pixel_size: 0.1,
        ..Default::default()
    };
    let (f, _) =
        field::load_field(std::path::Path::new("cases/reichstag/drawing.png"), &opts).unwrap();
    let c = DVec2::new(cx, cy);
    let (m, _) = contour::dual_contour(&f, cell, &Default::default());
    dump("contour", &m, c, 0.35, 0.1);
    let so = smooth::SmoothOptions::default();
    let (m, _) = smooth::untangle(m, &f, &so);
    dump("untangle", &m, c, 0.35, 0.1);
    let (m, _) = refine::refine(m, 2);
    dump("refine", &m, c, 0.25, 0.1);
    let (m, _) = smooth::smooth(m, &f, &so);
    dump("smooth", &m, c, 0.25, 0.1);
}
