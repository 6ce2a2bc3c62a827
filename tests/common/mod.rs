//! Synthetic fields for the tests: shapes drawn by coverage (anti-aliased),
//! so they exercise sub-pixel contour placement like real drawings.
#![allow(dead_code)]

use archmesh::field::Field;

/// F − α for a shape given by an inside test on pixel-unit coordinates
/// (y up), 4×4 supersampled; solid inside → −127 … fluid → +127.
pub fn field_from_shape(w: usize, h: usize, solid: impl Fn(f64, f64) -> bool) -> Field {
    let mut values = Vec::with_capacity(w * h);
    for j in 0..h {
        for i in 0..w {
            let mut cover = 0;
            for sy in 0..4 {
                for sx in 0..4 {
                    let x = i as f64 + (sx as f64 + 0.5) / 4.0;
                    let y = j as f64 + (sy as f64 + 0.5) / 4.0;
                    cover += solid(x, y) as i32;
                }
            }
            let f = 255.0 * (1.0 - cover as f64 / 16.0);
            values.push((f - 128.0) as f32);
        }
    }
    Field::from_values(w, h, values, 0.1)
}

/// A building-like block standing on the bottom frame with a dome.
pub fn block_with_dome(w: usize, h: usize) -> Field {
    let (x0, x1, top) = (w as f64 * 0.3, w as f64 * 0.7, h as f64 * 0.4);
    let (cx, rx, ry) = (w as f64 * 0.5, w as f64 * 0.1, h as f64 * 0.2);
    field_from_shape(w, h, move |x, y| {
        (x >= x0 && x <= x1 && y <= top)
            || (y >= top && ((x - cx) / rx).powi(2) + ((y - top) / ry).powi(2) <= 1.0)
    })
}
