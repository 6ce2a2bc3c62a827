//! Stage 1 — the input field. The drawing is read as a scalar field F on the
//! pixel lattice; the fluid (simulation) domain is where F ≥ α (paper §1).
//!
//! Coordinates inside the mesher are *pixel units with y up*: pixel (col,
//! row) of the image covers [col, col+1] × [H−row−1, H−row], so image row 0
//! is the top. Values are stored bottom row first. F is sampled by bilinear
//! interpolation between pixel centres; its gradient (for contour normals)
//! is the bilinear interpolation of central differences.

use crate::error::{shown, ArchmeshError};
use glam::DVec2;
use rayon::prelude::*;
use std::path::Path;

/// How F is derived from the pixels.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub enum Selection {
    /// F = luminance on a 0–255 scale (16-bit images are scaled by 1/257).
    /// Light is fluid, dark is solid with the default α = 128.
    Luminance,
    /// Pixels within `tolerance` (Euclidean RGB distance, 0–255 scale) of
    /// `rgb` are fluid. F = 128 + 127·(tol − d)/tol, clamped to [0, 255],
    /// so F = α = 128 exactly at distance `tolerance`.
    FluidColor { rgb: [u8; 3], tolerance: f64 },
    /// Pixels within `tolerance` of `rgb` are solid (F reversed).
    SolidColor { rgb: [u8; 3], tolerance: f64 },
}

/// Options of stage 1.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FieldOptions {
    /// Metres per pixel. Required; must be finite and > 0.
    pub pixel_size: f64,
    /// Isovalue α on the 0–255 scale. Default 128.
    pub isovalue: f64,
    /// How F is computed from the pixels. Default `Luminance`.
    pub selection: Selection,
    /// Gaussian pre-smoothing, σ in pixels; 0 disables. Default 0.
    /// Useful for scanned drawings with noisy edges.
    pub smoothing_sigma: f64,
}

impl Default for FieldOptions {
    fn default() -> Self {
        FieldOptions {
            pixel_size: 1.0,
            isovalue: 128.0,
            selection: Selection::Luminance,
            smoothing_sigma: 0.0,
        }
    }
}

/// The scalar field F, α already subtracted: its values are F − α, so that
/// the fluid is where the value is ≥ 0.
#[derive(Debug, Clone)]
pub struct Field {
    pub width: usize,
    pub height: usize,
    /// F − α per pixel, bottom row first.
    values: Values,
    /// Metres per pixel.
    pub pixel_size: f64,
}

/// How a field holds its values.
#[derive(Debug, Clone)]
enum Values {
    /// F − α itself.
    Float(Vec<f32>),
    /// An 8-bit grey drawing read as it is (luminance, no pre-smoothing):
    /// each pixel's grey level, 1 byte, and F − α of each level, computed
    /// as `Float` computes it, so the values are the same bits at a quarter
    /// of the memory (a 15 Mpx drawing: 15 MB instead of 60, which was the
    /// largest item of a run's peak).
    Grey {
        levels: Vec<u8>,
        of_level: Box<[f32; 256]>,
    },
}

impl Values {
    #[inline]
    fn get(&self, k: usize) -> f32 {
        match self {
            Values::Float(v) => v[k],
            Values::Grey { levels, of_level } => of_level[levels[k] as usize],
        }
    }

    /// Four values at once: one look at the storage for a bilinear sample
    /// or a central difference, not one per value (the field is read
    /// hundreds of millions of times a run). Always inlined: when the
    /// compiler left it out of `Field::sample`, the Reichstag at 0.2 m ran
    /// 52M instructions more.
    #[inline(always)]
    fn get4(&self, k: [usize; 4]) -> [f32; 4] {
        match self {
            Values::Float(v) => k.map(|k| v[k]),
            Values::Grey { levels, of_level } => k.map(|k| of_level[levels[k] as usize]),
        }
    }
}

/// Sets bit i of `row` (64 to a word) where `fluid(&pixels[i])`.
fn set_bits<T>(row: &mut [u64], pixels: &[T], fluid: impl Fn(&T) -> bool) {
    for (word, chunk) in row.iter_mut().zip(pixels.chunks(64)) {
        *word = chunk
            .iter()
            .enumerate()
            .fold(0, |acc, (b, p)| acc | u64::from(fluid(p)) << b);
    }
}

/// The field's signs, one bit a pixel: bit `i % 64` of word `i / 64` of
/// row `j` says whether pixel (i, j) is fluid (F ≥ α). A block of pixels
/// shares one sign when each of its rows does, a word at a time: the
/// topology check asks this of every grid edge's footprint, and reading
/// the pixels one by one was 6 % of a run.
pub struct SignBits {
    words_per_row: usize,
    words: Vec<u64>,
}

impl SignBits {
    /// Whether every pixel of columns × rows has the sign of the first.
    /// Both ranges must lie inside the field.
    pub fn share_sign(
        &self,
        cols: std::ops::RangeInclusive<usize>,
        rows: std::ops::RangeInclusive<usize>,
    ) -> bool {
        let (c0, c1, r0, r1) = (*cols.start(), *cols.end(), *rows.start(), *rows.end());
        let (w0, w1) = (c0 / 64, c1 / 64);
        let first = self.words[r0 * self.words_per_row + w0] >> (c0 % 64) & 1;
        // All ones where the first pixel is fluid, all zeros where solid.
        let want = 0u64.wrapping_sub(first);
        let lo = u64::MAX << (c0 % 64);
        let hi = u64::MAX >> (63 - c1 % 64);
        let n = self.words_per_row;
        if w0 == w1 {
            // The usual case: one word a row.
            let mask = lo & hi;
            return (r0..r1 + 1).all(|j| (self.words[j * n + w0] ^ want) & mask == 0);
        }
        (r0..r1 + 1).all(|j| {
            let words = &self.words[j * n + w0..=j * n + w1];
            (words[0] ^ want) & lo == 0
                && words[1..words.len() - 1].iter().all(|&x| x == want)
                && (words[words.len() - 1] ^ want) & hi == 0
        })
    }
}

/// F − α of a grey level, as the float path computes it from the level.
fn grey_minus_alpha(level: u8, alpha: f64) -> f32 {
    (level as f32 as f64 - alpha) as f32
}

impl Field {
    /// Builds a field from values given bottom row first (used by tests and
    /// by callers that already hold F − α).
    pub fn from_values(width: usize, height: usize, values: Vec<f32>, pixel_size: f64) -> Self {
        debug_assert_eq!(values.len(), width * height);
        Field {
            width,
            height,
            values: Values::Float(values),
            pixel_size,
        }
    }

    #[inline]
    pub fn at(&self, col: usize, row_from_bottom: usize) -> f32 {
        self.values.get(row_from_bottom * self.width + col)
    }

    /// The signs of F − α as bits, a row at a time (see [`SignBits`]).
    pub fn sign_bits(&self) -> SignBits {
        let (w, words_per_row) = (self.width, self.width.div_ceil(64));
        let mut words = vec![0u64; words_per_row * self.height];
        let rows = words.par_chunks_mut(words_per_row.max(1)).enumerate();
        match &self.values {
            Values::Float(v) => {
                rows.for_each(|(j, row)| set_bits(row, &v[j * w..][..w], |v| *v >= 0.0))
            }
            Values::Grey { levels, of_level } => {
                let fluid = of_level.map(|v| v >= 0.0);
                rows.for_each(|(j, row)| {
                    set_bits(row, &levels[j * w..][..w], |l| fluid[*l as usize])
                })
            }
        }
        SignBits {
            words_per_row,
            words,
        }
    }

    /// Per pixel (row-major, bottom row first), whether it is fluid (F ≥ α).
    pub fn fluid_mask(&self) -> Vec<bool> {
        match &self.values {
            Values::Float(v) => v.par_iter().map(|v| *v >= 0.0).collect(),
            Values::Grey { levels, of_level } => {
                let fluid = of_level.map(|v| v >= 0.0);
                levels.par_iter().map(|&l| fluid[l as usize]).collect()
            }
        }
    }

    /// Sets the pixels `range` (row-major indices, bottom row first) to
    /// `value`. A grey field keeps its bytes when some level has exactly
    /// that value (with α = 128, ±127 are levels 255 and 1), and holds
    /// floats from then on otherwise.
    pub fn fill(&mut self, range: std::ops::Range<usize>, value: f32) {
        if let Values::Grey { levels, of_level } = &mut self.values {
            match of_level.iter().position(|v| v.to_bits() == value.to_bits()) {
                Some(level) => {
                    levels[range].fill(level as u8);
                    return;
                }
                None => {
                    let floats = levels.iter().map(|&l| of_level[l as usize]).collect();
                    self.values = Values::Float(floats);
                }
            }
        }
        if let Values::Float(v) = &mut self.values {
            v[range].fill(value);
        }
    }

    #[inline]
    pub fn is_fluid_pixel(&self, col: usize, row: usize) -> bool {
        self.at(col, row) >= 0.0
    }

    /// Bilinear F − α at a point in pixel units (clamped to the image).
    pub fn sample(&self, p: DVec2) -> f64 {
        let (i0, j0, tx, ty) = self.cell_of(p);
        let i1 = (i0 + 1).min(self.width - 1);
        let j1 = (j0 + 1).min(self.height - 1);
        let w = self.width;
        let [a, b, c, d] = self
            .values
            .get4([j0 * w + i0, j0 * w + i1, j1 * w + i0, j1 * w + i1])
            .map(f64::from);
        let bottom = a + (b - a) * tx;
        let top = c + (d - c) * tx;
        bottom + (top - bottom) * ty
    }

    /// Gradient of F (per pixel), bilinear blend of central differences.
    pub fn gradient(&self, p: DVec2) -> DVec2 {
        let (i0, j0, tx, ty) = self.cell_of(p);
        let i1 = (i0 + 1).min(self.width - 1);
        let j1 = (j0 + 1).min(self.height - 1);
        let g = |i: usize, j: usize| self.central_difference(i, j);
        let bottom = g(i0, j0).lerp(g(i1, j0), tx);
        let top = g(i0, j1).lerp(g(i1, j1), tx);
        bottom.lerp(top, ty)
    }

    /// Unit normal of the isocontour pointing into the fluid (towards larger F),
    /// or `None` where the field is flat.
    pub fn normal(&self, p: DVec2) -> Option<DVec2> {
        let g = self.gradient(p);
        let len = g.length();
        (len > 1e-9).then(|| g / len)
    }

    /// Unit normal of the isocontour at a point on it, from a line fitted
    /// to contour points up to `half` pixels to either side. The image
    /// gradient of an anti-aliased slanted edge is a few degrees off its
    /// normal, which moves a QEF corner by a pixel per few cells; the
    /// contour itself is accurate to a small fraction of a pixel.
    pub fn contour_normal(&self, p: DVec2, half: f64) -> Option<DVec2> {
        let n0 = self.normal(p)?;
        let t = n0.perp();
        let on_contour = |q: DVec2| {
            let f = self.sample(q);
            // Search both ways along n0 for the sign change.
            let dir = if f < 0.0 { n0 } else { -n0 };
            let mut prev = q;
            for s in 1..=12 {
                let r = q + dir * (half * s as f64 / 6.0);
                if (self.sample(r) >= 0.0) != (f >= 0.0) {
                    return Some(self.crossing(prev, r));
                }
                prev = r;
            }
            None
        };
        // Least-squares line through contour points across ±half: the
        // direction of largest spread of the points.
        let pts: Vec<DVec2> = (-4..=4)
            .filter_map(|k| on_contour(p + t * (half * k as f64 / 4.0)))
            .collect();
        if pts.len() < 5 {
            return None;
        }
        let mean = pts.iter().copied().sum::<DVec2>() / pts.len() as f64;
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for q in &pts {
            let d = *q - mean;
            sxx += d.x * d.x;
            sxy += d.x * d.y;
            syy += d.y * d.y;
        }
        let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        let n = DVec2::new(angle.cos(), angle.sin()).perp();
        // Keep the orientation (into the fluid); reject chords that bend
        // round a corner.
        let n = if n.dot(n0) < 0.0 { -n } else { n };
        (n.dot(n0) > 0.94).then_some(n)
    }

    fn central_difference(&self, i: usize, j: usize) -> DVec2 {
        let il = i.saturating_sub(1);
        let ir = (i + 1).min(self.width - 1);
        let jd = j.saturating_sub(1);
        let ju = (j + 1).min(self.height - 1);
        let w = self.width;
        let [r, l, u, d] = self
            .values
            .get4([j * w + ir, j * w + il, ju * w + i, jd * w + i]);
        let dx = (r - l) as f64 / (ir - il).max(1) as f64;
        let dy = (u - d) as f64 / (ju - jd).max(1) as f64;
        DVec2::new(dx, dy)
    }

    /// Lower-left pixel-centre index and fractions for bilinear lookup.
    /// The pixels `sample` reads for any point in the box lo..=hi (pixel
    /// units): columns and rows, inclusive. Every sample in the box is a
    /// convex combination of these pixels, so when they share a sign, so do
    /// all the samples.
    pub fn footprint(
        &self,
        lo: DVec2,
        hi: DVec2,
    ) -> (
        std::ops::RangeInclusive<usize>,
        std::ops::RangeInclusive<usize>,
    ) {
        let (i_lo, j_lo, _, _) = self.cell_of(lo);
        let (i_hi, j_hi, _, _) = self.cell_of(hi);
        (
            i_lo..=(i_hi + 1).min(self.width - 1),
            j_lo..=(j_hi + 1).min(self.height - 1),
        )
    }

    fn cell_of(&self, p: DVec2) -> (usize, usize, f64, f64) {
        let fx = (p.x - 0.5).clamp(0.0, (self.width - 1) as f64);
        let fy = (p.y - 0.5).clamp(0.0, (self.height - 1) as f64);
        // fx, fy ≥ 0 (or NaN, which casts to 0 either way): the cast's
        // truncation is their floor, without the call into libm that
        // `floor` costs on baseline x86-64 (no rounding instruction), once
        // per field sample.
        let i0 = (fx as usize).min(self.width.saturating_sub(2));
        let j0 = (fy as usize).min(self.height.saturating_sub(2));
        let tx = if self.width > 1 { fx - i0 as f64 } else { 0.0 };
        let ty = if self.height > 1 { fy - j0 as f64 } else { 0.0 };
        (i0, j0, tx.clamp(0.0, 1.0), ty.clamp(0.0, 1.0))
    }

    /// Where F = α on the segment a→b, given opposite signs at the ends, by
    /// bisection (the bilinear field is monotone enough on one cell edge;
    /// several crossings resolve to one of them).
    pub fn crossing(&self, a: DVec2, b: DVec2) -> DVec2 {
        let (mut lo, mut hi) = (a, b);
        let lo_fluid = self.sample(a) >= 0.0;
        for _ in 0..24 {
            let mid = 0.5 * (lo + hi);
            if (self.sample(mid) >= 0.0) == lo_fluid {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// Extent in pixel units.
    pub fn size(&self) -> DVec2 {
        DVec2::new(self.width as f64, self.height as f64)
    }

    pub fn fluid_pixel_count(&self) -> usize {
        match &self.values {
            Values::Float(v) => v.par_iter().filter(|v| **v >= 0.0).count(),
            Values::Grey { levels, of_level } => levels
                .par_iter()
                .filter(|&&l| of_level[l as usize] >= 0.0)
                .count(),
        }
    }
}

/// Loads an image file and turns it into F − α.
pub fn load_field(
    path: &Path,
    opts: &FieldOptions,
) -> Result<(Field, image::DynamicImage), ArchmeshError> {
    let img = decode_image(path)?;
    let field = field_from_image(&img, opts, path)?;
    Ok((field, img))
}

/// Decodes with the `image` crate, guarded against decompression bombs.
pub fn decode_image(path: &Path) -> Result<image::DynamicImage, ArchmeshError> {
    let bad = |why: String| ArchmeshError::Image {
        path: path.to_path_buf(),
        why,
    };
    let meta = std::fs::metadata(path).map_err(|e| bad(format!("cannot read it ({e})")))?;
    if meta.len() == 0 {
        return Err(bad("the file is empty".into()));
    }
    let mut reader = image::ImageReader::open(path)
        .map_err(|e| bad(format!("cannot open it ({e})")))?
        .with_guessed_format()
        .map_err(|e| bad(format!("cannot read it ({e})")))?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(65_536);
    limits.max_image_height = Some(65_536);
    limits.max_alloc = Some(4 << 30);
    reader.limits(limits);
    let undecodable = |e: image::ImageError| {
        bad(format!(
            "cannot decode it as an image ({e}); give a PNG, JPEG, BMP, TIFF or PGM file"
        ))
    };
    let mut decoder = reader.into_decoder().map_err(undecodable)?;
    // A photographed or scanned drawing is often stored sideways with an
    // Exif orientation that every viewer applies: mesh what they show.
    let orientation = image::ImageDecoder::orientation(&mut decoder).map_err(undecodable)?;
    let copies = if turns_by_copy(orientation) { 2 } else { 1 };
    refuse_unaffordable(&decoder, copies, crate::headroom::bytes()).map_err(bad)?;
    let mut img = image::DynamicImage::from_decoder(decoder).map_err(undecodable)?;
    img.apply_orientation(orientation);
    Ok(img)
}

/// Whether applying the orientation makes a second copy of the pixels
/// (a quarter turn does; flips and a half turn are done in place).
fn turns_by_copy(o: image::metadata::Orientation) -> bool {
    use image::metadata::Orientation as O;
    matches!(
        o,
        O::Rotate90 | O::Rotate270 | O::Rotate90FlipH | O::Rotate270FlipH
    )
}

/// Refuses, before decoding, a drawing whose pixels and field would not
/// fit in `headroom` bytes: `copies` of the decoded pixels (two while a
/// quarter turn is applied) plus up to 4 bytes a pixel of field (a failed
/// allocation would abort the run).
fn refuse_unaffordable(
    decoder: &impl image::ImageDecoder,
    copies: u64,
    headroom: Option<u64>,
) -> Result<(), String> {
    let (w, h) = decoder.dimensions();
    let need = decoder
        .total_bytes()
        .saturating_mul(copies)
        .saturating_add(4 * u64::from(w) * u64::from(h));
    match headroom {
        Some(room) if need > room => Err(format!(
            "the drawing is {w} x {h} px and needs about {} MB to read, more than the {} MB this run may still take; scale it down (and raise pixel_size to match) or free memory",
            need >> 20,
            room >> 20
        )),
        _ => Ok(()),
    }
}

/// Converts decoded pixels into F − α, checks α against the data range.
pub fn field_from_image(
    img: &image::DynamicImage,
    opts: &FieldOptions,
    path: &Path,
) -> Result<Field, ArchmeshError> {
    check_options(opts)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w < 2 || h < 2 {
        return Err(ArchmeshError::Image {
            path: path.to_path_buf(),
            why: format!("it is {w}×{h} pixels; at least 2×2 are needed"),
        });
    }
    let alpha = opts.isovalue;
    let grey = opts.selection == Selection::Luminance
        && opts.smoothing_sigma == 0.0
        && !img.color().has_alpha()
        && img.color().bytes_per_pixel() == img.color().channel_count();
    let values = if grey {
        // An 8-bit grey image is copied as it is (its conversion to grey
        // is the identity, done pixel by pixel).
        let mut levels = match img.as_luma8() {
            Some(grey) => grey.as_raw().clone(),
            None => img.to_luma8().into_raw(),
        };
        check_isovalue(alpha, &levels, |l| f32::from(*l))?;
        flip_rows(&mut levels, w, h);
        Values::Grey {
            levels,
            of_level: Box::new(std::array::from_fn(|l| grey_minus_alpha(l as u8, alpha))),
        }
    } else {
        let mut f = raw_values(img, &opts.selection);
        refuse_unmatched_colour(&f, &opts.selection)?;
        if opts.smoothing_sigma > 0.0 {
            f = gaussian(f, w, h, opts.smoothing_sigma as f32);
        }
        check_isovalue(alpha, &f, |v| *v)?;
        // In place: one image-sized buffer, bottom row first.
        flip_rows(&mut f, w, h);
        for v in &mut f {
            *v = (*v as f64 - alpha) as f32;
        }
        Values::Float(f)
    };
    let field = Field {
        width: w,
        height: h,
        values,
        pixel_size: opts.pixel_size,
    };
    if field.fluid_pixel_count() == 0 {
        return Err(ArchmeshError::Image { path: path.to_path_buf(), why: format!("no pixel has F ≥ α = {alpha}, so there is no fluid to mesh; lower the isovalue or invert the drawing") });
    }
    Ok(field)
}

/// A colour selection must match some pixel: with none, the fluid (or the
/// solid) is nowhere, and the errors that followed (no fluid; extents in H
/// need a solid) sent the user to the isovalue or the extents instead.
/// `f` is [`raw_values`]'s: a pixel at the colour's distance `tolerance`
/// or nearer has F ≥ 128 (fluid colour), F ≤ 128 (solid colour).
fn refuse_unmatched_colour(f: &[f32], sel: &Selection) -> Result<(), ArchmeshError> {
    let (key, rgb, tolerance, matched) = match *sel {
        Selection::Luminance => return Ok(()),
        Selection::FluidColor { rgb, tolerance } => (
            "field.fluid_color",
            rgb,
            tolerance,
            f.iter().any(|&v| v >= 128.0),
        ),
        Selection::SolidColor { rgb, tolerance } => (
            "field.solid_color",
            rgb,
            tolerance,
            f.iter().any(|&v| v <= 128.0),
        ),
    };
    if matched {
        return Ok(());
    }
    Err(ArchmeshError::Option {
        key: key.into(),
        why: format!(
            "{rgb:?} is in no pixel within color_tolerance {} (RGB distance); pick the colour from the drawing, or raise the tolerance",
            shown(tolerance)
        ),
    })
}

/// α must lie on the 0–255 scale; the error gives the image's range.
fn check_isovalue<T>(
    alpha: f64,
    data: &[T],
    value: impl Fn(&T) -> f32,
) -> Result<(), ArchmeshError> {
    if (0.0..=255.0).contains(&alpha) {
        return Ok(());
    }
    let (lo, hi) = data.iter().fold((f32::MAX, f32::MIN), |(lo, hi), v| {
        (lo.min(value(v)), hi.max(value(v)))
    });
    Err(ArchmeshError::Option {
        key: "isovalue".into(),
        why: format!("{} is outside the image's value range [{lo}, {hi}] (0–255 scale); choose an α inside it", shown(alpha)),
    })
}

/// The range of pixel sizes, metres: a picometre to 1,000 km a pixel. Far
/// outside it the squares of coordinates and areas leave f64's range (1e160
/// m a pixel gave non-finite points, reported as a meshing failure).
pub const MIN_PIXEL_SIZE: f64 = 1e-12;
pub const MAX_PIXEL_SIZE: f64 = 1e6;

fn check_options(opts: &FieldOptions) -> Result<(), ArchmeshError> {
    let bad = |key: &str, why: String| {
        Err(ArchmeshError::Option {
            key: key.into(),
            why,
        })
    };
    if !(opts.pixel_size.is_finite() && opts.pixel_size > 0.0) {
        return bad(
            "pixel_size",
            format!(
                "{} must be a finite length > 0 in metres per pixel",
                shown(opts.pixel_size)
            ),
        );
    }
    if !(MIN_PIXEL_SIZE..=MAX_PIXEL_SIZE).contains(&opts.pixel_size) {
        return bad(
            "pixel_size",
            format!(
                "{} m per pixel is outside {MIN_PIXEL_SIZE:e} … {MAX_PIXEL_SIZE:e}; give metres per pixel",
                shown(opts.pixel_size)
            ),
        );
    }
    if !opts.isovalue.is_finite() {
        return bad(
            "isovalue",
            format!(
                "{} must be a finite number on the 0–255 scale",
                opts.isovalue
            ),
        );
    }
    if !(opts.smoothing_sigma.is_finite()
        && opts.smoothing_sigma >= 0.0
        && opts.smoothing_sigma <= 64.0)
    {
        return bad(
            "smoothing_sigma",
            format!("{} must be between 0 and 64 pixels", opts.smoothing_sigma),
        );
    }
    if let Selection::FluidColor { tolerance, .. } | Selection::SolidColor { tolerance, .. } =
        opts.selection
    {
        if !(tolerance.is_finite() && tolerance > 0.0) {
            return bad(
                "color_tolerance",
                format!("{tolerance} must be a finite distance > 0 on the 0–255 scale"),
            );
        }
    }
    Ok(())
}

/// F per pixel, top row first, on the 0–255 scale.
/// A drawing with transparency is read as if laid on white paper: a
/// transparent background is fluid, an opaque dark building solid (read
/// without its alpha, a transparent black background was solid).
fn raw_values(img: &image::DynamicImage, sel: &Selection) -> Vec<f32> {
    match sel {
        Selection::Luminance if img.color().has_alpha() => img
            .to_luma_alpha16()
            .pixels()
            .map(|p| over_white(p.0[0], p.0[1]) / 257.0)
            .collect(),
        Selection::Luminance => {
            if img.color().bytes_per_pixel() / img.color().channel_count().max(1) > 1 {
                img.to_luma16()
                    .into_raw()
                    .into_iter()
                    .map(|v| v as f32 / 257.0)
                    .collect()
            } else {
                img.to_luma8()
                    .into_raw()
                    .into_iter()
                    .map(|v| v as f32)
                    .collect()
            }
        }
        Selection::FluidColor { rgb, tolerance } => colour_values(img, *rgb, *tolerance, false),
        Selection::SolidColor { rgb, tolerance } => colour_values(img, *rgb, *tolerance, true),
    }
}

/// A 16-bit value of coverage `alpha` laid over white (65535).
fn over_white(value: u16, alpha: u16) -> f32 {
    let a = f32::from(alpha) / 65535.0;
    f32::from(value) * a + 65535.0 * (1.0 - a)
}

fn colour_values(img: &image::DynamicImage, rgb: [u8; 3], tol: f64, solid: bool) -> Vec<f32> {
    let value = |p: [f64; 3]| {
        let d = (0..3)
            .map(|k| (p[k] - rgb[k] as f64).powi(2))
            .sum::<f64>()
            .sqrt();
        let f = (128.0 + 127.0 * (tol - d) / tol).clamp(0.0, 255.0);
        (if solid { 256.0 - f } else { f }) as f32
    };
    if img.color().has_alpha() {
        img.to_rgba16()
            .pixels()
            .map(|p| {
                value(std::array::from_fn(|k| {
                    f64::from(over_white(p.0[k], p.0[3]) / 257.0)
                }))
            })
            .collect()
    } else {
        img.to_rgb8()
            .pixels()
            .map(|p| value(p.0.map(f64::from)))
            .collect()
    }
}

/// Swaps row r with row h − 1 − r, the pairs in parallel (a middle row
/// stays).
fn flip_rows<T: Send>(f: &mut [T], w: usize, h: usize) {
    if w == 0 {
        return;
    }
    let (top, rest) = f[..w * h].split_at_mut(h / 2 * w);
    let bottom = &mut rest[(h % 2) * w..];
    top.par_chunks_mut(w)
        .zip(bottom.par_chunks_mut(w).rev())
        .for_each(|(a, b)| a.swap_with_slice(b));
}

fn gaussian(f: Vec<f32>, w: usize, h: usize, sigma: f32) -> Vec<f32> {
    match image::ImageBuffer::<image::Luma<f32>, Vec<f32>>::from_raw(w as u32, h as u32, f.clone())
    {
        Some(buf) => image::imageops::blur(&buf, sigma).into_raw(),
        None => f,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn rows_flip_top_to_bottom_for_even_and_odd_heights() {
        for (w, h) in [(3, 4), (3, 5), (1, 1), (2, 0), (4, 2)] {
            let mut f: Vec<u32> = (0..w * h).collect();
            flip_rows(&mut f, w as usize, h as usize);
            let want: Vec<u32> = (0..h).rev().flat_map(|r| r * w..(r + 1) * w).collect();
            assert_eq!(f, want, "{w} × {h}");
        }
    }

    /// A 300 × 200 RGB drawing needs its 180,000 decoded bytes and 4
    /// bytes a pixel of field: refused below that headroom, read at it, and
    /// read when no headroom is known.
    #[test]
    fn a_drawing_that_would_not_fit_is_refused_before_decoding() {
        let img = image::DynamicImage::ImageRgb8(image::RgbImage::new(300, 200));
        let mut png = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .expect("encoded");
        let decoder = || {
            image::codecs::png::PngDecoder::new(std::io::Cursor::new(png.as_slice()))
                .expect("decoder")
        };
        let need = 300 * 200 * 3 + 4 * 300 * 200;
        let why = refuse_unaffordable(&decoder(), 1, Some(need - 1)).expect_err("refused");
        assert!(
            why.contains("300 x 200 px") && why.contains("scale it down"),
            "{why}"
        );
        assert!(refuse_unaffordable(&decoder(), 1, Some(need)).is_ok());
        assert!(refuse_unaffordable(&decoder(), 1, None).is_ok());
        assert!(
            refuse_unaffordable(&decoder(), 2, Some(need)).is_err(),
            "a quarter turn needs a second copy of the pixels"
        );
    }

    /// Exif for a TIFF-style block with one entry: orientation `value`.
    fn exif_orientation(value: u16) -> Vec<u8> {
        let mut exif = b"MM\0\x2a\0\0\0\x08\0\x01\x01\x12\0\x03\0\0\0\x01".to_vec();
        exif.extend(value.to_be_bytes());
        exif.extend([0, 0, 0, 0, 0, 0]);
        exif
    }

    /// A 3 × 2 drawing whose Exif says "turn a quarter clockwise to view"
    /// (orientation 6) is meshed as a viewer shows it: 2 × 3, its top-left
    /// pixel the stored bottom-left one.
    #[test]
    fn a_drawing_is_read_in_the_orientation_its_exif_gives() {
        let stored = image::GrayImage::from_raw(3, 2, vec![10, 20, 30, 40, 50, 60]).expect("3 × 2");
        let dir = std::env::temp_dir().join(format!("archmesh-exif-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        for (value, want) in [(1u16, (3, 2, 10)), (6, (2, 3, 40)), (3, (3, 2, 60))] {
            let path = dir.join(format!("turned{value}.png"));
            let mut file = std::io::BufWriter::new(std::fs::File::create(&path).expect("file"));
            let mut encoder = image::codecs::png::PngEncoder::new(&mut file);
            image::ImageEncoder::set_exif_metadata(&mut encoder, exif_orientation(value))
                .expect("png takes exif");
            image::ImageEncoder::write_image(
                encoder,
                stored.as_raw(),
                3,
                2,
                image::ExtendedColorType::L8,
            )
            .expect("encoded");
            drop(file);
            let img = decode_image(&path).expect("decoded");
            let top_left = img.to_luma8().get_pixel(0, 0)[0];
            assert_eq!(
                (img.width(), img.height(), top_left),
                want,
                "orientation {value}"
            );
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    fn grey_image(w: u32, h: u32, levels: &[u8]) -> image::DynamicImage {
        image::DynamicImage::ImageLuma8(
            image::GrayImage::from_raw(w, h, levels.to_vec()).expect("w × h levels"),
        )
    }

    fn opts(alpha: f64) -> FieldOptions {
        FieldOptions {
            isovalue: alpha,
            ..Default::default()
        }
    }

    proptest! {
        /// A grey drawing's field, held as levels, reads the very f32 bits
        /// the float path computes: F − α per pixel, bottom row first.
        #[test]
        fn grey_levels_read_as_the_float_path(
            (w, h, levels) in (2u32..9, 2u32..9).prop_flat_map(|(w, h)| {
                (Just(w), Just(h), proptest::collection::vec(any::<u8>(), (w * h) as usize))
            }),
            alpha in 0.0f64..255.0,
        ) {
            let mut levels = levels;
            levels[0] = 255; // some fluid, whatever α
            let img = grey_image(w, h, &levels);
            let field = field_from_image(&img, &opts(alpha), Path::new("t.png")).unwrap();
            let grey = matches!(field.values, Values::Grey { .. });
            prop_assert!(grey, "levels held as floats");
            let (w, h) = (w as usize, h as usize);
            for row in 0..h {
                for col in 0..w {
                    let level = levels[row * w + col];
                    let float = (level as f32 as f64 - alpha) as f32;
                    prop_assert_eq!(field.at(col, h - 1 - row).to_bits(), float.to_bits());
                }
            }
            let fluid = levels.iter().filter(|&&l| (l as f32 as f64 - alpha) as f32 >= 0.0).count();
            prop_assert_eq!(field.fluid_pixel_count(), fluid);
            prop_assert_eq!(field.fluid_mask().iter().filter(|f| **f).count(), fluid);
        }
    }

    proptest! {
        /// The bits say of a block of pixels what reading each pixel says,
        /// for blocks inside one word and across words, on float and grey
        /// fields.
        #[test]
        fn sign_bits_share_sign_as_the_pixels_do(
            (w, h, levels) in (2usize..150, 2usize..6).prop_flat_map(|(w, h)| {
                (Just(w), Just(h), proptest::collection::vec(prop_oneof![Just(0u8), Just(255u8), any::<u8>()], w * h))
            }),
            corners in proptest::collection::vec((0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0), 20),
            grey in any::<bool>(),
        ) {
            let mut levels = levels;
            levels[0] = 255; // some fluid, as a drawing needs
            let field = if grey {
                let img = grey_image(w as u32, h as u32, &levels);
                field_from_image(&img, &opts(128.0), Path::new("t.png")).unwrap()
            } else {
                let values = levels.iter().map(|&l| l as f32 - 128.0).collect();
                Field::from_values(w, h, values, 1.0)
            };
            let bits = field.sign_bits();
            for (a, b, c, d) in corners {
                let (c0, c1) = ((a * w as f64) as usize, (b * w as f64) as usize);
                let (r0, r1) = ((c * h as f64) as usize, (d * h as f64) as usize);
                let (cols, rows) = (c0.min(c1)..=c0.max(c1), r0.min(r1)..=r0.max(r1));
                let first = field.at(*cols.start(), *rows.start()) >= 0.0;
                let same = rows
                    .clone()
                    .all(|j| cols.clone().all(|i| (field.at(i, j) >= 0.0) == first));
                prop_assert_eq!(bits.share_sign(cols, rows), same);
            }
        }
    }

    #[test]
    fn fills_keep_levels_when_a_level_has_the_value_and_floats_otherwise() {
        let levels: Vec<u8> = (0..16).map(|k| (k * 17) as u8).collect();
        let img = grey_image(4, 4, &levels);
        let mut field = field_from_image(&img, &opts(128.0), Path::new("t.png")).unwrap();
        field.fill(0..3, -127.0);
        field.fill(5..6, 127.0);
        assert!(
            matches!(field.values, Values::Grey { .. }),
            "±127 are levels 1 and 255"
        );
        assert_eq!(
            [field.at(0, 0), field.at(2, 0), field.at(1, 1)],
            [-127.0, -127.0, 127.0]
        );

        let mut field = field_from_image(&img, &opts(100.5), Path::new("t.png")).unwrap();
        let before: Vec<f32> = (0..16).map(|k| field.at(k % 4, k / 4)).collect();
        field.fill(4..6, -127.0);
        assert!(
            matches!(field.values, Values::Float(_)),
            "no level is −127 with α = 100.5"
        );
        for (k, &was) in before.iter().enumerate() {
            let want = if (4..6).contains(&k) { -127.0 } else { was };
            assert_eq!(field.at(k % 4, k / 4), want, "pixel {k}");
        }
    }

    #[test]
    fn smoothed_and_colour_fields_hold_floats() {
        let levels: Vec<u8> = (0..16).map(|k| (k * 17) as u8).collect();
        let img = grey_image(4, 4, &levels);
        let smoothed = FieldOptions {
            smoothing_sigma: 1.0,
            ..opts(128.0)
        };
        let f = field_from_image(&img, &smoothed, Path::new("t.png")).unwrap();
        assert!(matches!(f.values, Values::Float(_)));
        let colour = FieldOptions {
            selection: Selection::FluidColor {
                rgb: [255, 255, 255],
                tolerance: 100.0,
            },
            ..opts(128.0)
        };
        let f = field_from_image(&img, &colour, Path::new("t.png")).unwrap();
        assert!(matches!(f.values, Values::Float(_)));
    }

    /// A building drawn opaque on a transparent background: laid on white,
    /// the background is fluid and the building solid, whatever colour the
    /// transparent pixels hold (black here), by luminance and by colour.
    #[test]
    fn transparency_reads_as_white_paper() {
        // 4 × 2: the left column opaque black, the rest transparent black;
        // the right column half covered by black.
        let mut img = image::RgbaImage::new(4, 2);
        for (x, _, p) in img.enumerate_pixels_mut() {
            *p = image::Rgba([0, 0, 0, [255, 0, 0, 128][x as usize]]);
        }
        let img = image::DynamicImage::ImageRgba8(img);
        let by_colour = FieldOptions {
            selection: Selection::FluidColor {
                rgb: [255, 255, 255],
                tolerance: 40.0,
            },
            ..opts(128.0)
        };
        for o in [opts(128.0), by_colour] {
            let f = field_from_image(&img, &o, Path::new("t.png")).unwrap();
            for row in 0..2 {
                assert!(f.at(0, row) < 0.0, "{o:?}: the opaque building is solid");
                assert!(
                    f.at(1, row) > 0.0 && f.at(2, row) > 0.0,
                    "{o:?}: the background is fluid"
                );
            }
        }
        let f = field_from_image(&img, &opts(128.0), Path::new("t.png")).unwrap();
        // Half black over white: 255 · (1 − 128/255) = 127.
        approx::assert_relative_eq!(f.at(3, 0), 127.0 - 128.0, max_relative = 1e-3);
    }

    /// A colour in no pixel is named, not reported as a drawing without
    /// fluid (the fluid colour) or without solids (the solid colour).
    #[test]
    fn a_colour_in_no_pixel_is_named() {
        let img = grey_image(2, 2, &[0, 255, 255, 0]);
        for (selection, key) in [
            (
                Selection::FluidColor {
                    rgb: [12, 200, 7],
                    tolerance: 40.0,
                },
                "field.fluid_color",
            ),
            (
                Selection::SolidColor {
                    rgb: [12, 200, 7],
                    tolerance: 40.0,
                },
                "field.solid_color",
            ),
        ] {
            let o = FieldOptions {
                selection,
                ..opts(128.0)
            };
            let err = field_from_image(&img, &o, Path::new("t.png"))
                .unwrap_err()
                .to_string();
            assert!(
                err.starts_with(&format!(
                    "option `{key}`: [12, 200, 7] is in no pixel within color_tolerance 40"
                )),
                "{err}"
            );
        }
    }
}
