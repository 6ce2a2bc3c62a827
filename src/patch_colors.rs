//! Colour-coded patches (the paper's future work): pixels of a given colour
//! along a solid's outline — red for a heated body, blue for a window —
//! name the patch of the wall faces next to them.
//!
//! Each pixel of the drawing gets the index of the first listed colour it
//! matches (RGB distance within the entry's tolerance), once, before the
//! image is dropped. A wall face then looks for a labelled pixel just
//! inside the solid from its midpoint (½, 1, 1½ and 2 pixels along the
//! normal: dark colours are solid, and the line drawn on the outline is
//! the solid's edge), then just outside (½ and 1 pixel: a light colour
//! reads as fluid and sits beside the wall instead). The first label found
//! names the face's patch; a face with none keeps the wall patch.

use crate::patches::PatchSpec;
use crate::ArchmeshError;
use glam::DVec2;
use std::path::Path;

/// One colour and the patch it names.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ColorPatch {
    /// RGB of the pixels that mark the patch.
    pub color: [u8; 3],
    /// RGB distance still counted as the colour. Default 40.
    pub tolerance: f64,
    pub patch: PatchSpec,
}

/// Default RGB distance of a colour patch.
pub const DEFAULT_TOLERANCE: f64 = 40.0;

/// The colour label of every pixel: 0 none, k for the k-th colour patch.
pub struct ColorLabels {
    width: usize,
    height: usize,
    pixel_size: f64,
    /// Bottom row first, like the field.
    labels: Vec<u8>,
}

/// Most colour patches (labels are one byte).
pub const MAX_COLOR_PATCHES: usize = 254;

/// Labels the pixels; an error names the first colour no pixel has.
pub fn label_pixels(
    img: &image::DynamicImage,
    patches: &[ColorPatch],
    pixel_size: f64,
    path: &Path,
) -> Result<ColorLabels, ArchmeshError> {
    let rgb = img.to_rgb8();
    let (width, height) = (rgb.width() as usize, rgb.height() as usize);
    let mut labels = vec![0u8; width * height];
    let mut found = vec![0usize; patches.len()];
    for (x, y, p) in rgb.enumerate_pixels() {
        if let Some(k) = patches.iter().position(|c| c.matches(p.0)) {
            let row = height - 1 - y as usize;
            labels[row * width + x as usize] = k as u8 + 1;
            found[k] += 1;
        }
    }
    if let Some(k) = found.iter().position(|&n| n == 0) {
        let c = &patches[k];
        let why = match taken_by_earlier(&rgb, patches, k) {
            Some(j) => format!(
                "{:?} (patch `{}`) labels no pixel of {}: every pixel within {} of it is also within {} of patches.by_color[{j}] {:?} (patch `{}`), listed first, which takes it; lower a tolerance so that the two do not overlap",
                c.color,
                c.patch.name,
                path.display(),
                c.tolerance,
                patches[j].tolerance,
                patches[j].color,
                patches[j].patch.name
            ),
            None => format!(
                "{:?} (patch `{}`) is in no pixel of {} within a distance of {}; check the colour, or raise its tolerance",
                c.color,
                c.patch.name,
                path.display(),
                c.tolerance
            ),
        };
        return Err(ArchmeshError::Option {
            key: format!("patches.by_color[{k}].color"),
            why,
        });
    }
    Ok(ColorLabels {
        width,
        height,
        pixel_size,
        labels,
    })
}

impl ColorPatch {
    /// Whether a pixel is within `tolerance` (RGB distance) of the colour.
    fn matches(&self, p: [u8; 3]) -> bool {
        let d2: f64 = (0..3)
            .map(|k| (p[k] as f64 - self.color[k] as f64).powi(2))
            .sum();
        d2 <= self.tolerance * self.tolerance
    }
}

/// For colour `k`, which labelled no pixel: the entry listed before it
/// that took the first pixel `k` matches, if one did (their tolerances
/// overlap, and the first listed wins). Only on the error path.
fn taken_by_earlier(rgb: &image::RgbImage, patches: &[ColorPatch], k: usize) -> Option<usize> {
    let p = rgb.pixels().find(|p| patches[k].matches(p.0))?;
    patches[..k].iter().position(|c| c.matches(p.0))
}

impl ColorLabels {
    /// The label of the pixel under `p` (metres), 0 off the drawing.
    fn at(&self, p: DVec2) -> u8 {
        let (x, y) = (p.x / self.pixel_size, p.y / self.pixel_size);
        if !(x >= 0.0 && y >= 0.0) {
            return 0;
        }
        let (i, j) = (x as usize, y as usize);
        if i >= self.width || j >= self.height {
            return 0;
        }
        self.labels[j * self.width + i]
    }

    /// The colour patch (index into the list) of the wall face a→b, whose
    /// fluid lies on its left.
    pub fn of_face(&self, a: DVec2, b: DVec2) -> Option<usize> {
        let mid = 0.5 * (a + b);
        let into_solid = -(b - a).perp().normalize_or_zero() * self.pixel_size;
        [0.5, 1.0, 1.5, 2.0, -0.5, -1.0]
            .into_iter()
            .map(|d| self.at(mid + into_solid * d))
            .find(|&l| l != 0)
            .map(|l| l as usize - 1)
    }
}
