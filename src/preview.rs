//! `preview.png` renderer: a quick look at a mesh without ParaView.
//!
//! The picture has two views of the same scene:
//!
//! * the **main view** shows the whole mesh bounding box, fitted to the
//!   requested width with a light margin and the aspect ratio kept;
//! * the **zoom inset**, below the main view (a mesh at least as wide as
//!   tall; the inset spans the picture's width) or beside it on the right
//!   (a taller mesh; a square), never over it, magnifies a region around a
//!   focus point (typically a sharp wall corner), kept inside the mesh's
//!   box. It has a coloured frame, and a rectangle of the same colour in
//!   the main view marks the region it shows.
//!
//! A blue square ([`Picture::with_mark`]) can mark one point in each view
//! that shows it: archmesh marks the worst cell.
//!
//! Each view draws, bottom to top: the optional grey drawing (faded) and
//! every mesh edge once as a thin anti-aliased dark line. An edge's opacity
//! is proportional to the on-screen thickness of the thinnest cell it
//! bounds (full opacity from about 4 px), so regions of cells smaller than
//! a pixel, including thin boundary-layer cells, read as an even grey tint
//! rather than a black blot. Edges shorter than a pixel are splatted as ink
//! into their pixel instead of being rasterised one by one.
//!
//! Mesh coordinates are metres with y up; picture row 0 is the top.
//! Everything is clipped to each view before it is drawn, so only geometry
//! inside a view costs time. Edges are Xiaolin Wu lines (`line_drawing`)
//! blended straight into the picture's RGB bytes, in horizontal strips
//! drawn in parallel: `tiny-skia`'s anti-aliased hairlines cost about ten
//! times as much per edge, and were most of the preview's time (a quarter
//! of a whole 0.2M-quad run). No picture is whole in memory: [`Picture`]
//! draws a band of canvas rows at a time, to be encoded before the next.

use crate::topology::PointQuads;
use glam::DVec2;
use image::{GrayImage, Rgb, RgbImage};
use line_drawing::XiaolinWu;
use rayon::prelude::*;

/// Options for [`render_preview`] and [`Picture::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct PreviewOptions {
    /// Output picture width in pixels. Default 1600; values below 16 are
    /// raised to 16. The height follows from the mesh aspect ratio (the
    /// main view at most twice the width tall) and the inset's place.
    pub width: u32,
    /// Height of the zoom inset (and its width, beside a tall mesh) as a
    /// fraction of the picture width, in 0..1. Default 0.35. Values outside
    /// 0.05..0.9 are clamped.
    pub inset_fraction: f64,
    /// Half the height of the region shown in the inset, in metres (its
    /// width follows from the inset's shape). `None` (default) = 6 % of
    /// the larger side of the mesh bounding box, at most a quarter of the
    /// smaller side.
    pub inset_half_height: Option<f64>,
}

impl Default for PreviewOptions {
    fn default() -> Self {
        Self {
            width: 1600,
            inset_fraction: 0.35,
            inset_half_height: None,
        }
    }
}

/// Colour of the inset frame and of the matching marker in the main view.
pub const FRAME_COLOUR: [u8; 3] = [220, 30, 30];
/// Colour of [`Picture::with_mark`]'s square (the worst cell).
pub const MARK_COLOUR: [u8; 3] = [20, 110, 230];
/// Half the side of that square, pixels.
const MARK_HALF_PX: f64 = 9.0;
/// Colour of mesh edges (drawn with an alpha that depends on edge length).
const EDGE_COLOUR: [u8; 3] = [20, 22, 34];
/// Picture background where nothing is drawn.
const PAPER: [u8; 3] = [255, 255, 255];
/// Fraction of the drawing's darkness kept when fading it (0 = invisible).
const BACKGROUND_STRENGTH: f64 = 0.3;
/// Frame thickness of the inset in pixels.
const FRAME_PX: u32 = 3;
/// Marker rectangle line thickness in the main view, pixels.
const MARKER_PX: u32 = 2;
/// Edge opacity per pixel of on-screen cell thickness: an edge's alpha is
/// `EDGE_INK * h` (clamped to `EDGE_ALPHA_MIN..=EDGE_ALPHA_MAX`), where `h` is
/// the thinnest adjacent cell's thickness in pixels. Regions of sub-pixel
/// cells then all get the same ink per pixel area (about `1 - exp(-2 ·
/// EDGE_INK)` darkening) whatever their size or aspect ratio.
const EDGE_INK: f64 = 0.22;
/// Opacity of edges between cells thicker than about 4 px.
const EDGE_ALPHA_MAX: f64 = 0.92;
/// Lowest edge opacity.
const EDGE_ALPHA_MIN: f64 = 0.004;

/// The mesh a preview draws.
#[derive(Clone, Copy)]
pub struct PreviewMesh<'a> {
    /// Vertices in metres (y up).
    pub points: &'a [DVec2],
    /// Vertex indices per cell; cells with out-of-range indices are skipped.
    pub quads: &'a [[u32; 4]],
    /// The quads around each point, if the caller has them: the preview
    /// lists the edges from it. A map with rows for other than
    /// `points.len()` points is not used; without one the preview builds it.
    pub around: Option<&'a PointQuads>,
}

impl<'a> PreviewMesh<'a> {
    /// The mesh, without its point → quads map.
    pub fn new(points: &'a [DVec2], quads: &'a [[u32; 4]]) -> Self {
        PreviewMesh {
            points,
            quads,
            around: None,
        }
    }
}

/// Render a preview picture of a quad mesh.
///
/// * `background`: optional greyscale drawing (e.g. the input image), drawn
///   faded under the mesh;
/// * `background_extent`: `[xmin, ymin, xmax, ymax]` in metres that the
///   background image covers (row 0 of the image is at `ymax`);
/// * `mesh`: the points and quads, and their map if the caller has it;
/// * `focus`: centre of the zoom inset, metres;
/// * `opts`: picture size and inset settings.
///
/// Returns a blank (white) `width × width/2` picture if there are no valid
/// quads or the mesh bounding box has zero or non-finite width or height.
/// [`Picture`] gives the same pixels a band of rows at a time.
pub fn render_preview(
    background: Option<&GrayImage>,
    background_extent: [f64; 4],
    mesh: PreviewMesh<'_>,
    focus: DVec2,
    opts: &PreviewOptions,
) -> RgbImage {
    Picture::new(background, background_extent, mesh, focus, opts).image()
}

/// A preview ready to be drawn, a band of canvas rows at a time: its
/// size, and each view's edges sorted into its strips. Drawn band by band
/// and encoded as it goes, the picture is never whole in memory: the
/// 1600-pixel canvas (3.1 MB of new pages) was the peak of small runs.
pub struct Picture<'a> {
    width: u32,
    height: u32,
    /// None for a blank picture.
    scene: Option<Scene<'a>>,
}

impl<'a> Picture<'a> {
    /// The picture [`render_preview`] draws (same arguments).
    pub fn new(
        background: Option<&'a GrayImage>,
        background_extent: [f64; 4],
        mesh: PreviewMesh<'_>,
        focus: DVec2,
        opts: &PreviewOptions,
    ) -> Self {
        let PreviewMesh {
            points,
            quads,
            around,
        } = mesh;
        let width = opts.width.max(16);
        let blank = Picture {
            width,
            height: (width / 2).max(1),
            scene: None,
        };
        let Some(bbox) = mesh_bbox(points, quads) else {
            return blank;
        };
        let Some(layout) = Layout::new(width, bbox, focus, opts) else {
            return blank;
        };
        let background = background
            .filter(|img| img.width() > 0 && img.height() > 0)
            .and_then(|img| Background::new(img, background_extent));
        let built;
        let around = match around.filter(|a| a.points() == points.len()) {
            Some(a) => a,
            None => {
                built = PointQuads::of_quads(points.len(), quads);
                &built
            }
        };
        // The edges go once both views have sorted theirs into strips.
        let edges = unique_edges(points, quads, around);
        let canvas = (layout.width, layout.height);
        let main = ViewStrips::new(
            points,
            &edges,
            layout.main,
            Ground::Paper,
            &background,
            canvas,
        );
        let inset = ViewStrips::new(
            points,
            &edges,
            layout.inset,
            Ground::Painted,
            &background,
            canvas,
        );
        // Marker of the inset region in the main view, then the frame.
        let [x0, y0] = layout.main.canvas_of(layout.inset.world_min());
        let [x1, y1] = layout.main.canvas_of(layout.inset.world_max());
        let marker = Frame {
            rect: [x0.min(x1), y0.min(y1), x0.max(x1), y0.max(y1)],
            thickness: MARKER_PX,
            min_size: 6.0,
            colour: FRAME_COLOUR,
            clip: None,
        };
        let (l, t) = (f64::from(layout.inset.left), f64::from(layout.inset.top));
        let (w, h) = (f64::from(layout.inset.w), f64::from(layout.inset.h));
        let frame = Frame {
            rect: [l, t, l + w, t + h],
            thickness: FRAME_PX,
            min_size: 0.0,
            colour: FRAME_COLOUR,
            clip: None,
        };
        Picture {
            width: layout.width,
            height: layout.height,
            scene: Some(Scene {
                background,
                main,
                marker,
                inset,
                frame,
                marks: [None, None],
            }),
        }
    }

    /// The picture with a square of [`MARK_COLOUR`] round `at` (metres) in
    /// each view that shows it: the worst cell, for the eye to find. A
    /// point outside the mesh's views, or not finite, marks nothing.
    pub fn with_mark(mut self, at: DVec2) -> Self {
        if let Some(scene) = &mut self.scene {
            scene.marks = [&scene.main.view, &scene.inset.view].map(|v| mark_in(v, at));
        }
        self
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    /// The whole picture in memory (the tests' and [`render_preview`]'s).
    pub fn image(&self) -> RgbImage {
        let (w, h) = (self.width, self.height);
        let mut bytes = vec![0u8; 3 * w as usize * h as usize];
        self.draw_rows(0, &mut bytes);
        RgbImage::from_raw(w, h, bytes).unwrap_or_else(|| RgbImage::from_pixel(w, h, Rgb(PAPER)))
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    /// Draws canvas rows `first..` into `rows` (RGB, `3 · width` bytes a
    /// row, whole rows): paper, the main view, its marker of the inset,
    /// the inset over it and the inset's frame, in that order, as the
    /// whole picture has them. The pixels do not depend on the rows asked
    /// for or the thread count.
    pub fn draw_rows(&self, first: usize, rows: &mut [u8]) {
        rows.fill(PAPER[0]);
        let Some(scene) = &self.scene else {
            return;
        };
        let width = self.width as usize;
        let bg = scene.background.as_ref();
        let [main_mark, inset_mark] = &scene.marks;
        scene.main.draw(bg, rows, first, width);
        scene.marker.draw(rows, first, width, self.height);
        if let Some(mark) = main_mark {
            mark.draw(rows, first, width, self.height);
        }
        scene.inset.draw(bg, rows, first, width);
        if let Some(mark) = inset_mark {
            mark.draw(rows, first, width, self.height);
        }
        scene.frame.draw(rows, first, width, self.height);
    }

    /// The picture's rows to `out`, `band` rows at a time (the last band
    /// shorter), drawn into two buffers of `band` rows: while `out` takes
    /// one band on this thread (the PNG encoder, which is serial and took
    /// two thirds of a small run's preview), the next band is drawn on the
    /// pool's other threads, so the drawing hides behind the encoding.
    /// Each band's bytes are drawn as before, whatever the threads.
    pub fn in_bands(
        &self,
        band: usize,
        mut out: impl FnMut(&[u8]) -> std::io::Result<()>,
    ) -> std::io::Result<()> {
        let (row, height) = (3 * self.width as usize, self.height as usize);
        if height == 0 {
            return Ok(());
        }
        let band = band.clamp(1, height);
        let bytes_from = |first: usize| row * band.min(height - first);
        let mut ready = vec![0u8; row * band];
        let mut next = vec![0u8; row * band];
        self.draw_rows(0, &mut ready[..bytes_from(0)]);
        let mut first = 0;
        loop {
            let after = first + band;
            if after >= height {
                return out(&ready[..bytes_from(first)]);
            }
            let mut written = Ok(());
            let next_rows = &mut next[..bytes_from(after)];
            rayon::in_place_scope(|scope| {
                scope.spawn(|_| self.draw_rows(after, next_rows));
                written = out(&ready[..bytes_from(first)]);
            });
            written?;
            std::mem::swap(&mut ready, &mut next);
            first = after;
        }
    }
}

/// Paper is one byte value thrice, so painting is filling bytes.
const _: () = assert!(PAPER[0] == PAPER[1] && PAPER[1] == PAPER[2]);

/// What a view's rectangle holds before the view is drawn.
#[derive(Clone, Copy, PartialEq)]
enum Ground {
    /// Paper only: nothing to paint over.
    Paper,
    /// Something else, to be painted over with paper first.
    Painted,
}

/// Bounding box `[xmin, ymin, xmax, ymax]` of the vertices used by valid quads.
fn mesh_bbox(points: &[DVec2], quads: &[[u32; 4]]) -> Option<[f64; 4]> {
    let mut lo = DVec2::splat(f64::INFINITY);
    let mut hi = DVec2::splat(f64::NEG_INFINITY);
    for q in quads {
        if let Some(c) = quad_points(points, q) {
            for p in c {
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
    }
    let ext = hi - lo;
    (ext.is_finite() && ext.x > 0.0 && ext.y > 0.0).then_some([lo.x, lo.y, hi.x, hi.y])
}

/// Corner positions of a quad, or `None` if an index is out of range or a
/// coordinate is not finite.
fn quad_points(points: &[DVec2], q: &[u32; 4]) -> Option<[DVec2; 4]> {
    let mut out = [DVec2::ZERO; 4];
    for (o, &i) in out.iter_mut().zip(q) {
        let p = *points.get(i as usize)?;
        if !p.is_finite() {
            return None;
        }
        *o = p;
    }
    Some(out)
}

/// A mesh edge: vertex indices `a < b` and the thickness in metres of the
/// thinnest cell it bounds (cell area / longest cell edge).
#[derive(Debug, Clone, Copy)]
struct Edge {
    a: u32,
    b: u32,
    thickness: f32,
}

/// Thickness of a quad in metres: |area| / longest edge (0 if degenerate).
fn quad_thickness(c: &[DVec2; 4]) -> f64 {
    let mut area2 = 0.0;
    let mut longest: f64 = 0.0;
    for k in 0..4 {
        let (p, q) = (c[k], c[(k + 1) % 4]);
        area2 += p.perp_dot(q);
        longest = longest.max(p.distance(q));
    }
    if longest > 0.0 {
        0.5 * area2.abs() / longest
    } else {
        0.0
    }
}

/// All distinct edges of the valid quads, ordered by (a, b), each with the
/// smallest thickness of its quads. Each point lists the sides of its
/// quads (from `around`) whose lower point it is, sorts that handful and
/// keeps each once: every point on its own, so chunks of points run in
/// parallel (a counting sort of all the sides by their lower point was
/// two serial passes, most of the preview at 4.6M quads). A quad listed
/// twice around a point gives its sides twice, and one copy is kept with
/// the same smallest thickness. The edges come in consecutive runs (one
/// per chunk of points, in order): joining them into one list copied 84 MB
/// for 7M edges, a quarter of the preview's time.
fn unique_edges(points: &[DVec2], quads: &[[u32; 4]], around: &PointQuads) -> Vec<Vec<Edge>> {
    let thickness: Vec<f32> = quads
        .par_iter()
        .map(|q| quad_points(points, q).map_or(f32::NAN, |c| quad_thickness(&c) as f32))
        .collect();
    const CHUNK: usize = 1 << 14;
    (0..points.len().div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let (first, last) = (c * CHUNK, ((c + 1) * CHUNK).min(points.len()));
            let mut bucket: Vec<(u32, f32)> = Vec::new();
            let mut out = Vec::new();
            for lo in first as u32..last as u32 {
                bucket.clear();
                for &q in around.of(lo) {
                    let h = thickness[q as usize];
                    if h.is_nan() {
                        continue;
                    }
                    let c = quads[q as usize];
                    for k in 0..4 {
                        let (a, b) = (c[k], c[(k + 1) % 4]);
                        if a != b && a.min(b) == lo {
                            bucket.push((a.max(b), h));
                        }
                    }
                }
                bucket.sort_unstable_by_key(|s| s.0);
                push_deduplicated(&mut out, lo, &bucket);
            }
            out
        })
        .collect()
}

/// Appends one edge per distinct `hi` of a sorted bucket, with the smallest
/// thickness among its copies.
fn push_deduplicated(out: &mut Vec<Edge>, lo: u32, bucket: &[(u32, f32)]) {
    for &(hi, h) in bucket {
        match out.last_mut() {
            Some(e) if e.a == lo && e.b == hi => e.thickness = e.thickness.min(h),
            _ => out.push(Edge {
                a: lo,
                b: hi,
                thickness: h,
            }),
        }
    }
}

/// A view: a pixel rectangle of the canvas showing a world rectangle.
#[derive(Debug, Clone, Copy)]
struct View {
    /// Canvas column of the view's left edge.
    left: u32,
    /// Canvas row of the view's top edge.
    top: u32,
    /// Size in pixels.
    w: u32,
    h: u32,
    /// World x at the left edge and world y at the top edge, metres.
    wx0: f64,
    wy1: f64,
    /// Pixels per metre.
    scale: f64,
}

impl View {
    /// World → view-local pixel coordinates (x right, y down).
    fn px_of(&self, p: DVec2) -> DVec2 {
        DVec2::new((p.x - self.wx0) * self.scale, (self.wy1 - p.y) * self.scale)
    }
    /// World → canvas pixel coordinates.
    fn canvas_of(&self, p: DVec2) -> [f64; 2] {
        let q = self.px_of(p);
        [q.x + f64::from(self.left), q.y + f64::from(self.top)]
    }
    /// World coordinates of the view's bottom-left corner.
    fn world_min(&self) -> DVec2 {
        DVec2::new(self.wx0, self.wy1 - f64::from(self.h) / self.scale)
    }
    /// World coordinates of the view's top-right corner.
    fn world_max(&self) -> DVec2 {
        DVec2::new(self.wx0 + f64::from(self.w) / self.scale, self.wy1)
    }
}

/// Picture size and the two views. The inset never covers the main view:
/// below it for a mesh at least as wide as tall (the inset then spans the
/// picture's width, showing a region as much wider than tall as its panel
/// is), beside it on the right for a taller one (a square). Its region is
/// moved, as little as it takes, inside the mesh's box where it fits
/// there, so that it shows mesh rather than paper past the domain's edge;
/// the focus stays in it.
#[derive(Debug, Clone, Copy)]
struct Layout {
    width: u32,
    height: u32,
    main: View,
    inset: View,
}

impl Layout {
    fn new(width: u32, bbox: [f64; 4], focus: DVec2, opts: &PreviewOptions) -> Option<Self> {
        let [xmin, ymin, xmax, ymax] = bbox;
        let (bw, bh) = (xmax - xmin, ymax - ymin);
        let margin = (f64::from(width) * 0.015).round().max(4.0) as u32;
        let avail_w = width.checked_sub(2 * margin).filter(|&w| w >= 4)?;
        let frac = if opts.inset_fraction.is_finite() {
            opts.inset_fraction.clamp(0.05, 0.9)
        } else {
            0.35
        };
        let side = ((f64::from(width) * frac).round() as u32).clamp(8, avail_w);
        // The main view's width beside the inset, for a tall mesh, when
        // there is room for one left of it.
        let beside = avail_w
            .checked_sub(side + margin)
            .filter(|&w| w >= 4 && bh > bw);
        let room_w = beside.unwrap_or(avail_w);
        let max_h = 2 * width;
        let scale = (f64::from(room_w) / bw).min(f64::from(max_h) / bh);
        if !(scale.is_finite() && scale > 0.0) {
            return None;
        }
        let main_w = ((bw * scale).ceil() as u32).clamp(1, room_w);
        let main_h = ((bh * scale).ceil() as u32).clamp(1, max_h);
        let centre = DVec2::new(0.5 * (xmin + xmax), 0.5 * (ymin + ymax));
        // Both views' tops on the margin when side by side.
        let main = View {
            left: margin + (room_w - main_w) / 2,
            top: margin,
            w: main_w,
            h: main_h,
            // The world box centred in the (rounded-up) pixel box.
            wx0: centre.x - 0.5 * f64::from(main_w) / scale,
            wy1: centre.y + 0.5 * f64::from(main_h) / scale,
            scale,
        };
        let (left, top, w, h, height) = match beside {
            Some(_) => (
                width - margin - side,
                margin,
                side,
                side,
                main_h.max(side) + 2 * margin,
            ),
            None => (
                margin,
                2 * margin + main_h,
                avail_w,
                side,
                main_h + side + 3 * margin,
            ),
        };
        let hw = opts
            .inset_half_height
            .filter(|h| h.is_finite() && *h > 0.0)
            .unwrap_or_else(|| default_half_height(bw, bh));
        let inset_scale = f64::from(h) / (2.0 * hw);
        if !(inset_scale.is_finite() && inset_scale > 0.0) {
            return None;
        }
        let half = DVec2::new(0.5 * f64::from(w) / inset_scale, hw);
        let focus = if focus.is_finite() { focus } else { centre };
        let at = DVec2::new(
            into_span(focus.x, half.x, xmin, xmax),
            into_span(focus.y, half.y, ymin, ymax),
        );
        let inset = View {
            left,
            top,
            w,
            h,
            wx0: at.x - half.x,
            wy1: at.y + half.y,
            scale: inset_scale,
        };
        Some(Self {
            width,
            height,
            main,
            inset,
        })
    }
}

/// The inset region's default half-height, metres: 6 % of the mesh box's
/// longer side, and no more than a quarter of its shorter one, so that a
/// long, low domain (a street of buildings) is still magnified.
fn default_half_height(bw: f64, bh: f64) -> f64 {
    (0.06 * bw.max(bh)).min(0.25 * bw.min(bh))
}

/// The centre of a region of half-extent `half` round `at`, moved as
/// little as it takes to lie within `lo..hi`; the span's middle when the
/// region is wider than the span (it then shows all of it).
fn into_span(at: f64, half: f64, lo: f64, hi: f64) -> f64 {
    if 2.0 * half >= hi - lo {
        0.5 * (lo + hi)
    } else {
        at.clamp(lo + half, hi - half)
    }
}

/// Greyscale drawing with its world extent.
struct Background<'a> {
    img: &'a GrayImage,
    extent: [f64; 4],
}

impl<'a> Background<'a> {
    fn new(img: &'a GrayImage, extent: [f64; 4]) -> Option<Self> {
        let [x0, y0, x1, y1] = extent;
        let ok = extent.iter().all(|v| v.is_finite()) && x1 > x0 && y1 > y0;
        ok.then_some(Self { img, extent })
    }

    /// The horizontal bilinear tap at world x, or `None` outside the image.
    fn tap_x(&self, x: f64) -> Option<Tap> {
        let [x0, _, x1, _] = self.extent;
        let w = self.img.width();
        Tap::at((x - x0) / (x1 - x0) * f64::from(w), w)
    }

    /// The vertical bilinear tap at world y (image rows run down).
    fn tap_y(&self, y: f64) -> Option<Tap> {
        let [_, y0, _, y1] = self.extent;
        let h = self.img.height();
        Tap::at((y1 - y) / (y1 - y0) * f64::from(h), h)
    }

    /// The two image rows a vertical tap blends, read once per view row.
    fn rows(&self, ty: &Tap) -> [&[u8]; 2] {
        let w = self.img.width() as usize;
        let raw: &[u8] = self.img.as_raw();
        [ty.lo, ty.hi].map(|j| &raw[j as usize * w..(j as usize + 1) * w])
    }

    /// The grey of the four pixels a sample blends when they are one.
    fn one_grey(rows: [&[u8]; 2], tx: &Tap) -> Option<u8> {
        let [lo, hi] = rows;
        let (i, j) = (tx.lo as usize, tx.hi as usize);
        let g = lo[i];
        (lo[j] == g && hi[i] == g && hi[j] == g).then_some(g)
    }

    /// Bilinearly interpolated grey value where the two taps cross, `rows`
    /// being those of `ty`.
    fn sample(rows: [&[u8]; 2], tx: &Tap, ty: &Tap) -> f64 {
        let px = |row: &[u8], i: u32| f64::from(row[i as usize]);
        let [lo, hi] = rows;
        let top = px(lo, tx.lo) * (1.0 - tx.t) + px(lo, tx.hi) * tx.t;
        let bot = px(hi, tx.lo) * (1.0 - tx.t) + px(hi, tx.hi) * tx.t;
        top * (1.0 - ty.t) + bot * ty.t
    }
}

/// One axis of a bilinear lookup: the two pixel indices around a sample
/// position and the weight of the second. Bilinear interpolation is
/// separable, so a view computes one tap per column and one per row
/// instead of one pair per pixel.
struct Tap {
    lo: u32,
    hi: u32,
    t: f64,
}

impl Tap {
    /// The tap at `u` pixels (pixel centres at half-integers) along an axis
    /// of `n` pixels; `None` outside `0..=n`.
    fn at(u: f64, n: u32) -> Option<Tap> {
        if !(0.0..=f64::from(n)).contains(&u) {
            return None;
        }
        let u = u - 0.5;
        let iu = u.floor();
        let index = |i: f64| i.clamp(0.0, f64::from(n - 1)) as u32;
        Some(Tap {
            lo: index(iu),
            hi: index(iu + 1.0),
            t: u - iu,
        })
    }
}

/// What a picture draws: both views, the marker and the frame.
struct Scene<'a> {
    background: Option<Background<'a>>,
    main: ViewStrips,
    marker: Frame,
    inset: ViewStrips,
    frame: Frame,
    /// The marks of [`Picture::with_mark`] in the main view and the inset.
    marks: [Option<Frame>; 2],
}

/// The square round `at` in view `v`, cut to the view, if the view shows `at`.
fn mark_in(v: &View, at: DVec2) -> Option<Frame> {
    let (lo, hi) = (v.world_min(), v.world_max());
    let inside = at.is_finite() && at.cmpge(lo).all() && at.cmple(hi).all();
    let [x, y] = v.canvas_of(at);
    let r = MARK_HALF_PX;
    let (l, t) = (f64::from(v.left), f64::from(v.top));
    inside.then_some(Frame {
        rect: [x - r, y - r, x + r, y + r],
        thickness: MARKER_PX,
        min_size: 0.0,
        colour: MARK_COLOUR,
        clip: Some([l, t, l + f64::from(v.w), t + f64::from(v.h)]),
    })
}

/// A view and what each of its strips draws: the runs of edges sorted into
/// the strips (run by run, in parallel: a serial pass over all the runs'
/// edges into the strips was a tenth of the preview at 4.6M quads), and
/// the drawing's columns under it.
struct ViewStrips {
    view: View,
    ground: Ground,
    /// False for a view that does not fit the canvas (the layout never
    /// makes one): it is not drawn.
    fits: bool,
    runs: Vec<Vec<RunEdges>>,
    columns: Vec<Option<Tap>>,
}

impl ViewStrips {
    fn new(
        points: &[DVec2],
        edges: &[Vec<Edge>],
        view: View,
        ground: Ground,
        background: &Option<Background>,
        (cw, ch): (u32, u32),
    ) -> Self {
        let fits = u64::from(view.left) + u64::from(view.w) <= u64::from(cw)
            && u64::from(view.top) + u64::from(view.h) <= u64::from(ch);
        let clip = ClipRect::for_view(&view);
        let runs: Vec<Vec<RunEdges>> = if fits {
            edges
                .par_iter()
                .map(|run| view_edges(points, run, &view, &clip))
                .collect()
        } else {
            Vec::new()
        };
        let columns: Vec<Option<Tap>> = match background {
            Some(bg) if fits => (0..view.w)
                .map(|i| bg.tap_x(view.wx0 + (f64::from(i) + 0.5) / view.scale))
                .collect(),
            _ => Vec::new(),
        };
        ViewStrips {
            view,
            ground,
            fits,
            runs,
            columns,
        }
    }

    /// Draws the view's part of canvas rows `first..` (held in `rows`, of
    /// `width` pixels), strip by strip in parallel: paper (unless the
    /// ground is paper already), the faded drawing, then the edges. A strip
    /// the rows cut is drawn in its part, with the strip's own edges, so
    /// each pixel sees the lines and ink it sees in the whole picture.
    fn draw(&self, bg: Option<&Background>, rows: &mut [u8], first: usize, width: usize) {
        let stride = 3 * width;
        let v = &self.view;
        let (left, top, w, h) = (v.left as usize, v.top as usize, v.w as usize, v.h as usize);
        let lo = first.max(top);
        let hi = first
            .saturating_add(rows.len() / stride.max(1))
            .min(top + h);
        if !self.fits || lo >= hi {
            return;
        }
        // The rows of each strip within lo..hi, with the strip and the
        // view row it starts at.
        let mut parts: Vec<(usize, usize, &mut [u8])> = Vec::new();
        let mut rest = &mut rows[stride * (lo - first)..stride * (hi - first)];
        let mut row = lo;
        while row < hi {
            let s = (row - top) / STRIP_ROWS;
            let end = (top + (s + 1) * STRIP_ROWS).min(hi);
            let (part, tail) = std::mem::take(&mut rest).split_at_mut(stride * (end - row));
            parts.push((s, row - top, part));
            rest = tail;
            row = end;
        }
        // Each job's strips share one ink buffer, written with zeros before
        // each use. A fresh (zeroed) buffer per strip was read before it was
        // written, so each of its pages faulted twice, the second time with
        // a TLB flush on the other core: a third of a small run's page faults.
        // How many strips a job takes follows the thread count; the pixels
        // do not, as each strip zeroes what it uses.
        let per_job = parts
            .len()
            .div_ceil(2 * rayon::current_num_threads())
            .max(1);
        parts.into_par_iter().with_min_len(per_job).for_each_init(
            Vec::new,
            |ink, (s, view_row, bytes)| {
                let mut band = Band {
                    rows: bytes.len() / stride,
                    bytes,
                    stride,
                    left,
                    w,
                };
                if self.ground == Ground::Painted {
                    band.fill(PAPER);
                }
                if let Some(bg) = bg {
                    draw_background(&mut band, v, bg, &self.columns, view_row);
                }
                draw_strip_of_runs(&mut band, &self.runs, s, view_row, ink);
            },
        );
    }
}

/// The rows of one strip of a view that are drawn at once (all of them, or
/// the part a band of the picture holds), inside the band's RGB bytes:
/// `rows` rows of the view's `w` pixels, each starting `left` pixels into
/// a canvas row of `stride` bytes.
struct Band<'a> {
    bytes: &'a mut [u8],
    stride: usize,
    left: usize,
    w: usize,
    rows: usize,
}

impl Band<'_> {
    /// The view's pixels in row `row` of the band, 3 bytes each.
    fn row(&mut self, row: usize) -> &mut [u8] {
        let start = row * self.stride + 3 * self.left;
        &mut self.bytes[start..start + 3 * self.w]
    }

    /// Pixel `(x, row)` of the band, `x < w` and `row < rows`.
    fn px(&mut self, x: usize, row: usize) -> &mut [u8] {
        &mut self.row(row)[3 * x..3 * x + 3]
    }

    fn fill(&mut self, colour: [u8; 3]) {
        for row in 0..self.rows {
            for px in self.row(row).chunks_exact_mut(3) {
                px.copy_from_slice(&colour);
            }
        }
    }
}

/// The faded drawing under a band whose first row is view row `first`:
/// bilinear samples, `columns` holding the view's horizontal taps (at the
/// default 1600 px width the background is about a million samples, the
/// preview's largest cost on small meshes). Where the four pixels of a
/// sample are one grey, as over most of a drawing's flat fills, the faded
/// value comes from a table: the blend and the rounding of the other
/// samples were most of a small run's preview. (The table fades the exact
/// grey; the blend's rounding could tip a grey whose fade ends in .5 by
/// one level, so a flat fill of such a grey came out speckled.)
fn draw_background(
    band: &mut Band,
    view: &View,
    bg: &Background,
    columns: &[Option<Tap>],
    first: usize,
) {
    let faded_grey: [u8; 256] = std::array::from_fn(|g| faded(g as f64));
    for row in 0..band.rows {
        let j = first + row;
        let Some(ty) = bg.tap_y(view.wy1 - (j as f64 + 0.5) / view.scale) else {
            continue;
        };
        let rows = bg.rows(&ty);
        for (px, tx) in band.row(row).chunks_exact_mut(3).zip(columns) {
            let Some(tx) = tx else { continue };
            let v = match Background::one_grey(rows, tx) {
                Some(g) => faded_grey[g as usize],
                None => faded(Background::sample(rows, tx, &ty)),
            };
            px.copy_from_slice(&[v, v, v]);
        }
    }
}

/// Draws strip `s` from every run's strips, in run order, into `band`,
/// which holds the strip's rows from view row `top` on (all of them, or
/// the part a band of the picture cuts): the lines first, then the ink of
/// every run's drops in those rows. That is what one list of the strip's
/// edges in edge order draws.
fn draw_strip_of_runs(
    band: &mut Band,
    runs: &[Vec<RunEdges>],
    s: usize,
    top: usize,
    ink: &mut Vec<f64>,
) {
    let mine = || runs.iter().filter_map(|r| r.get(s));
    for work in mine() {
        draw_strip(band, &work.segments, top);
    }
    let pixels = top * band.w..(top + band.rows) * band.w;
    let drops = mine()
        .flat_map(|work| work.drops.iter().copied())
        .filter(|(k, _)| pixels.contains(k));
    blend_ink(band, drops, pixels.start, ink);
}

/// Sums a band's ink drops (view pixel indices, `first` the band's first
/// pixel) per pixel and blends [`EDGE_COLOUR`] over it, at opacity
/// 1 − e^(−ink). `ink` is scratch space, of any length and content.
fn blend_ink(
    band: &mut Band,
    drops: impl IntoIterator<Item = (usize, f64)>,
    first: usize,
    ink: &mut Vec<f64>,
) {
    let mut drops = drops.into_iter().peekable();
    if drops.peek().is_none() {
        return;
    }
    ink.clear();
    ink.resize(band.w * band.rows, 0.0);
    for (k, v) in drops {
        ink[k - first] += v;
    }
    let c = EDGE_COLOUR.map(f64::from);
    for (k, &amount) in ink.iter().enumerate() {
        if amount > 0.0 {
            blend(band.px(k % band.w, k / band.w), c, 1.0 - (-amount).exp());
        }
    }
}

/// Rows of a strip of a view: its edges are drawn strip by strip, in
/// parallel. Fixed, so the picture does not depend on the thread count.
const STRIP_ROWS: usize = 32;

/// An edge to draw: its end points in view pixels, clipped to the view,
/// and its opacity.
#[derive(Debug, Clone, Copy)]
struct Segment {
    p0: [f32; 2],
    p1: [f32; 2],
    alpha: f32,
}

/// Edges as one view sees them: those of one run, or what one strip draws.
#[derive(Debug, Clone, Default)]
struct RunEdges {
    /// The edges a pixel or longer, to draw.
    segments: Vec<Segment>,
    /// Ink drops (view pixel index, alpha × length) of the shorter ones.
    drops: Vec<(usize, f64)>,
}

/// One run's edges as `view` sees them, sorted into its strips as they
/// come (no list of the run's edges in between: at 4.6M quads the main
/// view's drops alone were 150 MB, copied once more into the strips).
fn view_edges(points: &[DVec2], run: &[Edge], view: &View, clip: &ClipRect) -> Vec<RunEdges> {
    let (w, h) = (view.w as usize, view.h as usize);
    let mut strips = Strips::new(w, h);
    for e in run {
        let (p, q) = (
            view.px_of(points[e.a as usize]),
            view.px_of(points[e.b as usize]),
        );
        let alpha =
            (EDGE_INK * f64::from(e.thickness) * view.scale).clamp(EDGE_ALPHA_MIN, EDGE_ALPHA_MAX);
        let len = p.distance(q);
        if len < 1.0 {
            if let Some(k) = pixel_index(w, h, 0.5 * (p + q)) {
                strips.add_drop(k, alpha * len);
            }
            continue;
        }
        let Some((p0, p1)) = clip.clip_segment(p, q) else {
            continue;
        };
        strips.add_segment(Segment {
            p0: [p0.x as f32, p0.y as f32],
            p1: [p1.x as f32, p1.y as f32],
            alpha: alpha as f32,
        });
    }
    strips.strips
}

/// Row-major index of the pixel holding `p` (view pixels) in a `w × h`
/// picture; None outside it.
fn pixel_index(w: usize, h: usize, p: DVec2) -> Option<usize> {
    if !(p.x >= 0.0 && p.y >= 0.0) {
        return None;
    }
    let (i, j) = (p.x as usize, p.y as usize);
    (i < w && j < h).then(|| j * w + i)
}

/// What each strip of a `w × h` view must draw, in edge order (so each
/// pixel sees its lines and sums its ink drops in the same order whatever
/// the thread count): the segments whose rows, grown by 2 for the
/// anti-aliasing, meet it, and the drops in its pixels. The ink is summed
/// strip by strip rather than in a buffer of the whole view (7 MB at the
/// default width, most of a small run's peak memory).
struct Strips {
    /// Pixels in a strip: its rows times the view's width.
    strip_pixels: usize,
    strips: Vec<RunEdges>,
}

impl Strips {
    fn new(w: usize, h: usize) -> Strips {
        Strips {
            strip_pixels: w * STRIP_ROWS,
            strips: vec![RunEdges::default(); h.div_ceil(STRIP_ROWS).max(1)],
        }
    }

    fn last(&self) -> usize {
        self.strips.len() - 1
    }

    fn strip_of_row(&self, y: f32) -> usize {
        ((y.max(0.0) as usize) / STRIP_ROWS).min(self.last())
    }

    fn add_segment(&mut self, seg: Segment) {
        let (y0, y1) = (seg.p0[1].min(seg.p1[1]), seg.p0[1].max(seg.p1[1]));
        let (first, last) = (self.strip_of_row(y0 - 2.0), self.strip_of_row(y1 + 2.0));
        for strip in &mut self.strips[first..=last] {
            strip.segments.push(seg);
        }
    }

    /// Ink `v` in view pixel `k`.
    fn add_drop(&mut self, k: usize, v: f64) {
        let s = (k / self.strip_pixels).min(self.last());
        self.strips[s].drops.push((k, v));
    }
}

/// [`Strips`] of whole runs, one after another.
#[cfg(test)]
fn by_strip(runs: Vec<RunEdges>, w: usize, h: usize) -> Vec<RunEdges> {
    let mut strips = Strips::new(w, h);
    for run in runs {
        for seg in run.segments {
            strips.add_segment(seg);
        }
        for (k, v) in run.drops {
            strips.add_drop(k, v);
        }
    }
    strips.strips
}

/// Draws a strip's segments as 1 px anti-aliased lines (Xiaolin Wu's), in
/// edge order, each blended over what is drawn; `top` is the view row of
/// the band's first row. Only the band's rows are touched.
fn draw_strip(band: &mut Band, segments: &[Segment], top: usize) {
    let (w, rows) = (band.w as i64, band.rows as i64);
    let top = top as i64;
    let colour = EDGE_COLOUR.map(f64::from);
    for seg in segments {
        // Wu's lines put pixel centres on whole numbers; ours are at +0.5.
        let centre = |p: [f32; 2]| (p[0] - 0.5, p[1] - 0.5);
        let (a, b) = (centre(seg.p0), centre(seg.p1));
        // The end columns (rows, for steep lines) are shared with the next
        // edges: half ink each, so an edge leaves ink in proportion to its
        // length and mesh vertices do not show as dots.
        let steep = (b.1 - a.1).abs() > (b.0 - a.0).abs();
        let major = |p: (f32, f32)| if steep { p.1 } else { p.0 };
        let ends = [major(a).round() as i64, major(b).round() as i64];
        for ((x, y), cover) in XiaolinWu::<f32, i64>::new(a, b) {
            let row = y - top;
            if (0..w).contains(&x) && (0..rows).contains(&row) {
                let at_end = ends.contains(&if steep { y } else { x });
                let cover = if at_end { 0.5 * cover } else { cover };
                let px = band.px(x as usize, row as usize);
                blend(px, colour, f64::from(seg.alpha * cover));
            }
        }
    }
}

/// The drawing's grey `g` (0..=255) as the preview shows it, faded
/// towards white.
fn faded(g: f64) -> u8 {
    to_u8(255.0 - (255.0 - g) * BACKGROUND_STRENGTH)
}

/// A channel value rounded half up and clamped to 0..=255: `round()` is a
/// libm call on baseline x86-64, and the preview rounds a few million
/// times.
#[inline]
fn to_u8(v: f64) -> u8 {
    (v.clamp(0.0, 255.0) + 0.5) as u8
}

/// Source-over blend of colour `c` (0..255 per channel) with opacity `a`
/// (0..1) onto an RGB pixel.
fn blend(px: &mut [u8], c: [f64; 3], a: f64) {
    let a = a.clamp(0.0, 1.0);
    for (d, s) in px.iter_mut().zip(c) {
        *d = to_u8(f64::from(*d) * (1.0 - a) + s * a);
    }
}

/// Axis-aligned clip rectangle in view pixel coordinates.
struct ClipRect {
    lo: DVec2,
    hi: DVec2,
}

impl ClipRect {
    /// The view's pixel rectangle grown by 2 px so clipped geometry has no
    /// visible seams at the view border.
    fn for_view(view: &View) -> Self {
        Self {
            lo: DVec2::splat(-2.0),
            hi: DVec2::new(f64::from(view.w) + 2.0, f64::from(view.h) + 2.0),
        }
    }

    /// Liang–Barsky segment clipping; `None` if the segment misses the box.
    fn clip_segment(&self, p: DVec2, q: DVec2) -> Option<(DVec2, DVec2)> {
        let d = q - p;
        let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
        for (den, num) in [
            (-d.x, p.x - self.lo.x),
            (d.x, self.hi.x - p.x),
            (-d.y, p.y - self.lo.y),
            (d.y, self.hi.y - p.y),
        ] {
            if den == 0.0 {
                if num < 0.0 {
                    return None;
                }
            } else {
                let t = num / den;
                if den < 0.0 {
                    t0 = t0.max(t);
                } else {
                    t1 = t1.min(t);
                }
                if t0 > t1 {
                    return None;
                }
            }
        }
        Some((p + d * t0, p + d * t1))
    }
}

/// An axis-aligned rectangular outline `[x0, y0, x1, y1]` (canvas pixels,
/// edges on pixel boundaries after rounding) of `thickness` pixels inside
/// the rectangle, in [`FRAME_COLOUR`]. The rectangle is grown about its
/// centre to at least `min_size` pixels so tiny regions stay visible.
struct Frame {
    rect: [f64; 4],
    thickness: u32,
    min_size: f64,
    colour: [u8; 3],
    /// Canvas rectangle `[x0, y0, x1, y1]` the frame is cut to (None: the
    /// canvas): a mark in the inset stays inside it.
    clip: Option<[f64; 4]>,
}

impl Frame {
    /// Draws the frame's part of canvas rows `first..` (held in `rows`, of
    /// `width` pixels) of a `height`-row canvas.
    fn draw(&self, rows: &mut [u8], first: usize, width: usize, height: u32) {
        let [mut x0, mut y0, mut x1, mut y1] = self.rect;
        if !self.rect.iter().all(|v| v.is_finite()) || width == 0 {
            return;
        }
        for (a, b) in [(&mut x0, &mut x1), (&mut y0, &mut y1)] {
            let grow = (self.min_size - (*b - *a)).max(0.0) * 0.5;
            *a -= grow;
            *b += grow;
        }
        let [lx, ly, cw, ch] = self
            .clip
            .unwrap_or([0.0, 0.0, width as f64, f64::from(height)]);
        let (cw, ch) = (cw.min(width as f64), ch.min(f64::from(height)));
        let (lx, ly) = (lx.max(0.0), ly.max(0.0));
        let (x0, x1) = (x0.round(), x1.round());
        let (y0, y1) = (y0.round(), y1.round());
        let t = f64::from(self.thickness);
        let stride = 3 * width;
        let last = first.saturating_add(rows.len() / stride);
        let mut fill = |ax: f64, ay: f64, bx: f64, by: f64| {
            let (ax, bx) = (ax.max(lx).min(cw) as usize, bx.max(lx).min(cw) as usize);
            let (ay, by) = (ay.max(ly).min(ch) as usize, by.max(ly).min(ch) as usize);
            for j in ay.max(first)..by.min(last) {
                let row = &mut rows[stride * (j - first)..stride * (j - first + 1)];
                for px in row[3 * ax.min(bx)..3 * bx].chunks_exact_mut(3) {
                    px.copy_from_slice(&self.colour);
                }
            }
        };
        fill(x0, y0, x1, (y0 + t).min(y1)); // top
        fill(x0, (y1 - t).max(y0), x1, y1); // bottom
        fill(x0, y0, (x0 + t).min(x1), y1); // left
        fill((x1 - t).max(x0), y0, x1, y1); // right
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        /// Drawing strip by strip gives the very pixels of one strip the
        /// height of the view: no segment is missed at a strip's border, and
        /// each pixel sees its lines in the same order.
        #[test]
        fn strips_draw_what_one_strip_draws(
            ends in proptest::collection::vec((0f32..120.0, 0f32..100.0, 0f32..120.0, 0f32..100.0, 0.01f32..1.0), 1..60),
        ) {
            let (w, h) = (120u32, 100u32);
            let segments: Vec<Segment> = ends
                .iter()
                .map(|&(x0, y0, x1, y1, alpha)| Segment { p0: [x0, y0], p1: [x1, y1], alpha })
                .collect();
            let mut whole = grey_canvas(w as usize, h as usize);
            let mut striped = whole.clone();
            let blank = whole.clone();
            draw_strip(&mut bands(&mut whole, w as usize, h as usize)[0], &segments, 0);
            let run = RunEdges { segments: segments.clone(), drops: Vec::new() };
            let strips = by_strip(vec![run], w as usize, h as usize);
            for (s, (band, work)) in bands(&mut striped, w as usize, STRIP_ROWS).iter_mut().zip(&strips).enumerate() {
                draw_strip(band, &work.segments, s * STRIP_ROWS);
            }
            proptest::prop_assert!(whole == striped);
            proptest::prop_assert!(whole != blank, "nothing was drawn");
            proptest::prop_assert!(margins_untouched(&striped, w as usize));
        }

        /// Ink summed strip by strip, from several runs, gives the pixels of
        /// ink summed over the whole view in one piece.
        #[test]
        fn strips_ink_what_one_strip_inks(
            runs in proptest::collection::vec(
                proptest::collection::vec((0usize..120 * 100, 0.01f64..2.0), 0..40), 1..5),
        ) {
            let (w, h) = (120usize, 100usize);
            let runs: Vec<RunEdges> = runs
                .into_iter()
                .map(|drops| RunEdges { segments: Vec::new(), drops })
                .collect();
            let all: Vec<(usize, f64)> = runs.iter().flat_map(|r| r.drops.clone()).collect();
            let mut whole = grey_canvas(w, h);
            let mut striped = whole.clone();
            blend_ink(&mut bands(&mut whole, w, h)[0], all.iter().copied(), 0, &mut Vec::new());
            let strips = by_strip(runs, w, h);
            proptest::prop_assert_eq!(strips.iter().map(|s| s.drops.len()).sum::<usize>(), all.len());
            // One scratch buffer for every strip, as a job of the preview uses it.
            let mut ink = vec![7.0; 3];
            for (s, (band, work)) in bands(&mut striped, w, STRIP_ROWS).iter_mut().zip(&strips).enumerate() {
                blend_ink(band, work.drops.iter().copied(), s * STRIP_ROWS * w, &mut ink);
            }
            proptest::prop_assert!(whole == striped);
            proptest::prop_assert!(margins_untouched(&striped, w));
        }
    }

    proptest::proptest! {
        /// Each run sorted into strips on its own, the strips drawn from
        /// every run in run order: the pixels of drawing all the runs'
        /// lines, then all their ink, over the whole view.
        #[test]
        fn strips_of_runs_draw_what_the_whole_view_draws(
            runs in proptest::collection::vec((
                proptest::collection::vec((0f32..120.0, 0f32..100.0, 0f32..120.0, 0f32..100.0, 0.01f32..1.0), 0..12),
                proptest::collection::vec((0usize..120 * 100, 0.01f64..2.0), 0..20),
            ), 1..5),
        ) {
            let (w, h) = (120usize, 100usize);
            let runs: Vec<RunEdges> = runs
                .into_iter()
                .map(|(ends, drops)| RunEdges {
                    segments: ends
                        .iter()
                        .map(|&(x0, y0, x1, y1, alpha)| Segment { p0: [x0, y0], p1: [x1, y1], alpha })
                        .collect(),
                    drops,
                })
                .collect();
            let mut whole = grey_canvas(w, h);
            let blank = whole.clone();
            let mut striped = whole.clone();
            let lines: Vec<Segment> = runs.iter().flat_map(|r| r.segments.clone()).collect();
            {
                let mut one = bands(&mut whole, w, h);
                draw_strip(&mut one[0], &lines, 0);
                blend_ink(&mut one[0], runs.iter().flat_map(|r| r.drops.clone()), 0, &mut Vec::new());
            }
            let per_run: Vec<Vec<RunEdges>> = runs.into_iter().map(|r| by_strip(vec![r], w, h)).collect();
            let mut ink = Vec::new();
            for (s, band) in bands(&mut striped, w, STRIP_ROWS).iter_mut().enumerate() {
                draw_strip_of_runs(band, &per_run, s, s * STRIP_ROWS, &mut ink);
            }
            proptest::prop_assert!(whole == striped);
            proptest::prop_assert!(margins_untouched(&striped, w));
            let drew = !lines.is_empty() || per_run.iter().flatten().any(|s| !s.drops.is_empty());
            proptest::prop_assert_eq!(whole != blank, drew);
        }
    }

    /// Columns of grey canvas left and right of the test views.
    const LEFT: usize = 3;

    /// A grey canvas for a `w × h` view, [`LEFT`] columns in from each side.
    fn grey_canvas(w: usize, h: usize) -> Vec<u8> {
        vec![200; 3 * (w + 2 * LEFT) * h]
    }

    /// The canvas's view in bands of `rows` rows (one band for `rows >= h`).
    fn bands(bytes: &mut [u8], w: usize, rows: usize) -> Vec<Band<'_>> {
        let stride = 3 * (w + 2 * LEFT);
        bytes
            .chunks_mut(stride * rows)
            .map(|bytes| Band {
                rows: bytes.len() / stride,
                bytes,
                stride,
                left: LEFT,
                w,
            })
            .collect()
    }

    /// Nothing drawn outside the view's columns.
    fn margins_untouched(bytes: &[u8], w: usize) -> bool {
        bytes.chunks(3 * (w + 2 * LEFT)).all(|row| {
            let (left, right) = (&row[..3 * LEFT], &row[3 * (LEFT + w)..]);
            left.iter().chain(right).all(|&b| b == 200)
        })
    }

    /// `n × n` unit-square grid on `[0, n]²`.
    fn grid(n: u32) -> (Vec<DVec2>, Vec<[u32; 4]>) {
        let mut pts = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                pts.push(DVec2::new(f64::from(i), f64::from(j)));
            }
        }
        let id = |i: u32, j: u32| j * (n + 1) + i;
        let mut quads = Vec::new();
        for j in 0..n {
            for i in 0..n {
                quads.push([id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        (pts, quads)
    }

    fn lum(p: &Rgb<u8>) -> u32 {
        (u32::from(p[0]) + u32::from(p[1]) + u32::from(p[2])) / 3
    }

    #[test]
    fn a_mark_squares_its_point_in_each_view_that_shows_it() {
        let (pts, quads) = grid(10);
        let opts = PreviewOptions {
            width: 400,
            ..PreviewOptions::default()
        };
        let focus = DVec2::new(2.0, 2.0);
        let picture = || Picture::new(None, [0.0; 4], PreviewMesh::new(&pts, &quads), focus, &opts);
        let plain = picture().image();
        let is_mark = |p: &Rgb<u8>| p.0 == MARK_COLOUR;
        assert!(
            !plain.pixels().any(is_mark),
            "the plain picture has mark pixels"
        );
        // Off the mesh's views, or not finite: nothing marked.
        for off in [DVec2::new(50.0, 50.0), DVec2::NAN] {
            assert_eq!(picture().with_mark(off).image(), plain, "{off}");
        }
        // At (2.2, 1.8), inside both views: a square of side 2 · 9 px round
        // the point in each, drawn over the mesh, nowhere else.
        let at = DVec2::new(2.2, 1.8);
        let marked = picture().with_mark(at).image();
        let layout = Layout::new(400, [0.0, 0.0, 10.0, 10.0], focus, &opts).unwrap();
        let squares: Vec<[f64; 2]> = [layout.main, layout.inset]
            .map(|v| v.canvas_of(at))
            .to_vec();
        // Pixel (i, j) lies within a mark's reach of the centre [x, y].
        let near = |i: u32, j: u32, [x, y]: [f64; 2]| {
            (f64::from(i) - x).abs() <= 10.0 && (f64::from(j) - y).abs() <= 10.0
        };
        for [x, y] in &squares {
            let (x, y) = (x.round() as u32, y.round() as u32);
            for k in 0..=16 {
                for (i, j) in [(x - 8 + k, y - 9), (x - 8 + k, y + 8), (x - 9, y - 8 + k)] {
                    assert!(is_mark(marked.get_pixel(i, j)), "mark pixel ({i}, {j})");
                }
            }
        }
        for (i, j, p) in marked.enumerate_pixels() {
            let near_a_square = squares.iter().any(|&c| near(i, j, c));
            if is_mark(p) {
                assert!(near_a_square, "stray mark pixel ({i}, {j})");
            } else if !near_a_square {
                assert_eq!(p, plain.get_pixel(i, j), "pixel ({i}, {j}) changed");
            }
        }
        // A mark beside the inset's edge is cut to the inset: none of its
        // pixels falls outside, in the paper round the frame.
        let v = layout.inset;
        let edge = v.world_min() + DVec2::splat(1e-3);
        let cut = picture().with_mark(edge).image();
        let (l, t) = (v.left, v.top);
        for (i, j, p) in cut.enumerate_pixels() {
            if is_mark(p) && !near(i, j, layout.main.canvas_of(edge)) {
                assert!(
                    i >= l && i < l + v.w && j >= t && j < t + v.h,
                    "({i}, {j}) outside the inset"
                );
            }
        }
        assert!(cut.pixels().filter(|p| is_mark(p)).count() > 0);
    }

    #[test]
    fn grid_preview_has_edges_paper_and_inset_frame() {
        let (pts, quads) = grid(10);
        let opts = PreviewOptions {
            width: 400,
            ..PreviewOptions::default()
        };
        let focus = DVec2::new(2.0, 2.0);
        let img = render_preview(None, [0.0; 4], PreviewMesh::new(&pts, &quads), focus, &opts);
        assert_eq!(img.width(), 400);
        assert!(img.pixels().any(|p| lum(p) < 100), "no dark edge pixels");
        assert!(img.pixels().any(|p| lum(p) > 240), "no light pixels");

        let layout = Layout::new(400, [0.0, 0.0, 10.0, 10.0], focus, &opts).unwrap();
        assert_eq!(img.height(), layout.height);
        // A square mesh: the inset below the main view, the picture's
        // width less its margins wide, 0.35 · 400 px tall.
        let v = layout.inset;
        assert_eq!((v.left, v.w, v.h), (6, 388, 140));
        assert_eq!(v.top, layout.main.top + layout.main.h + 6);
        let sides = (0..v.w).flat_map(|k| [(v.left + k, v.top), (v.left + k, v.top + v.h - 1)]);
        let ends = (0..v.h).flat_map(|k| [(v.left, v.top + k), (v.left + v.w - 1, v.top + k)]);
        for (i, j) in sides.chain(ends) {
            assert_eq!(
                img.get_pixel(i, j).0,
                FRAME_COLOUR,
                "frame pixel ({i}, {j})"
            );
        }
        // Marker in the main view around the focus.
        let [mx, my] = layout.main.canvas_of(focus - DVec2::splat(0.6));
        let found = (0..4).any(|d| img.get_pixel(mx as u32 + d, my as u32 - d).0 == FRAME_COLOUR);
        assert!(found, "no marker near ({mx}, {my})");
        // Grid lines are visible in the inset: 10 m * 0.06 = 0.6 m half-width,
        // 140 px / 1.2 m, so the edge x = 2 crosses the inset centre column.
        let centre = (v.left + v.w / 2, v.top + v.h / 4);
        assert!(lum(img.get_pixel(centre.0, centre.1)) < 200);
    }

    /// Two pixel rectangles share no pixel.
    fn apart(a: &View, b: &View) -> bool {
        a.left + a.w <= b.left
            || b.left + b.w <= a.left
            || a.top + a.h <= b.top
            || b.top + b.h <= a.top
    }

    proptest::proptest! {
        /// Whatever the mesh box's shape and the focus in it: both views
        /// lie in the picture and apart (the inset never hides the mesh),
        /// below for a box at least as wide as tall and beside it for a
        /// taller one (room allowing); the main view shows the whole box;
        /// the inset's region holds the focus, and lies inside the box
        /// along each axis it fits in.
        #[test]
        fn the_inset_never_covers_the_main_view_and_shows_the_mesh(
            width in 16u32..2400,
            frac in 0.0f64..1.0,
            (x0, y0) in (-1e3f64..1e3, -1e3f64..1e3),
            (bw, bh) in (1e-2f64..1e4, 1e-2f64..1e4),
            (fx, fy) in (0.0f64..=1.0, 0.0f64..=1.0),
            half in proptest::option::of(1e-3f64..1e3),
        ) {
            let bbox = [x0, y0, x0 + bw, y0 + bh];
            let focus = DVec2::new(x0 + fx * bw, y0 + fy * bh);
            let opts = PreviewOptions { width, inset_fraction: frac, inset_half_height: half };
            let l = Layout::new(width, bbox, focus, &opts).expect("a layout");
            let (m, v) = (l.main, l.inset);
            proptest::prop_assert_eq!(l.width, width);
            for view in [&m, &v] {
                proptest::prop_assert!(view.left + view.w <= l.width && view.top + view.h <= l.height);
            }
            proptest::prop_assert!(apart(&m, &v), "{:?} over {:?}", v, m);
            if bw >= bh {
                proptest::prop_assert!(v.top >= m.top + m.h, "not below");
            }
            let (lo, hi) = (m.world_min(), m.world_max());
            let slack = 1e-9 * (bw + bh + x0.abs() + y0.abs());
            proptest::prop_assert!(lo.x <= x0 + slack && lo.y <= y0 + slack);
            proptest::prop_assert!(hi.x >= x0 + bw - slack && hi.y >= y0 + bh - slack);
            let (lo, hi) = (v.world_min(), v.world_max());
            proptest::prop_assert!(focus.cmpge(lo - slack).all() && focus.cmple(hi + slack).all());
            for (a, b, start, span) in [(lo.x, hi.x, x0, bw), (lo.y, hi.y, y0, bh)] {
                if b - a < span {
                    proptest::prop_assert!(a >= start - slack && b <= start + span + slack);
                }
            }
        }
    }

    #[test]
    fn a_tall_mesh_has_its_inset_beside_it() {
        let opts = PreviewOptions::default();
        let focus = DVec2::new(1.0, 5.0);
        let l = Layout::new(1600, [0.0, 0.0, 2.0, 6.0], focus, &opts).unwrap();
        // 24 px margins, a 560 px square on the right, the main view left
        // of it: the room is 1600 - 3 · 24 - 560 = 968 px wide.
        assert_eq!(
            (l.inset.left, l.inset.top, l.inset.w, l.inset.h),
            (1016, 24, 560, 560)
        );
        assert_eq!((l.main.top, l.main.w, l.main.h), (24, 968, 2904));
        assert_eq!(l.height, 2904 + 48);
        // The region's default half-height: 6 % of 6 m, at most 2 m / 4.
        assert!((l.inset.world_max().y - l.inset.world_min().y - 0.72).abs() < 1e-9);
    }

    /// The picture of one scene (a warped grid over a drawing, both views,
    /// the marker and the frame) is pinned by its checksum, so a change of
    /// any pixel shows. Its value was last set when the inset moved from
    /// over the main view to below it (the lines and the ink, looked at,
    /// are those drawn before); a deliberate change of the drawing
    /// updates it.
    #[test]
    fn a_scene_draws_the_pinned_picture() {
        const PINNED_HEIGHT: u32 = 283;
        const PINNED_CRC32: u32 = 3_789_774_353;
        let (pts, quads, bg) = pinned_scene();
        let img = render_preview(
            Some(&bg),
            PINNED_EXTENT,
            PreviewMesh::new(&pts, &quads),
            PINNED_FOCUS,
            &pinned_options(),
        );
        assert_eq!((img.width(), img.height()), (320, PINNED_HEIGHT));
        assert_eq!(crc32fast::hash(img.as_raw()), PINNED_CRC32);
    }

    /// The pinned scene's mesh (a warped 24 × 24 grid) and drawing.
    fn pinned_scene() -> (Vec<DVec2>, Vec<[u32; 4]>, GrayImage) {
        let (mut pts, quads) = grid(24);
        for p in &mut pts {
            *p = DVec2::new(
                p.x + 0.15 * (0.7 * p.y).sin(),
                p.y * 0.5 + 0.1 * (0.9 * p.x).cos(),
            );
        }
        let bg = GrayImage::from_fn(48, 24, |i, j| image::Luma([((i * 5 + j * 11) % 256) as u8]));
        (pts, quads, bg)
    }

    const PINNED_EXTENT: [f64; 4] = [0.0, 0.0, 24.0, 12.0];
    const PINNED_FOCUS: DVec2 = DVec2::new(12.0, 6.0);

    fn pinned_options() -> PreviewOptions {
        PreviewOptions {
            width: 320,
            ..PreviewOptions::default()
        }
    }

    /// Drawn a band of rows at a time, of any height (bands that cut the
    /// views' strips, the marker and the frame), on one thread or three,
    /// the picture is the whole one's. The whole one is pinned by the test
    /// above (the pinned scene, whose edges are all lines), and a grid of
    /// cells under a pixel puts ink drops in the cut strips.
    #[test]
    fn bands_of_any_height_draw_the_whole_picture() {
        let (pts, quads, bg) = pinned_scene();
        let bands = [1, 7, STRIP_ROWS - 1, STRIP_ROWS, STRIP_ROWS + 1, 100];
        bands_draw_the_whole(&pts, &quads, Some(&bg), &bands, false);
        let (pts, quads) = grid(400);
        bands_draw_the_whole(&pts, &quads, None, &[7, STRIP_ROWS + 1], true);
    }

    /// The check of [`bands_of_any_height_draw_the_whole_picture`] on one
    /// scene (at the pinned scene's extent, focus and options); `drops`:
    /// whether the main view must hold ink drops.
    fn bands_draw_the_whole(
        pts: &[DVec2],
        quads: &[[u32; 4]],
        bg: Option<&GrayImage>,
        bands: &[usize],
        drops: bool,
    ) {
        let pool = |n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .expect("pool")
        };
        let mesh = || PreviewMesh::new(pts, quads);
        let opts = pinned_options();
        let whole =
            pool(1).install(|| render_preview(bg, PINNED_EXTENT, mesh(), PINNED_FOCUS, &opts));
        let picture = Picture::new(bg, PINNED_EXTENT, mesh(), PINNED_FOCUS, &opts);
        assert_eq!((picture.width(), picture.height()), whole.dimensions());
        let main = &picture.scene.as_ref().expect("drawn").main;
        let dropped = main.runs.iter().flatten().any(|s| !s.drops.is_empty());
        assert_eq!(dropped, drops, "ink drops in the main view");
        for threads in [1, 3] {
            for &band in bands {
                let mut bytes = Vec::new();
                pool(threads)
                    .install(|| {
                        picture.in_bands(band, |rows| {
                            bytes.extend_from_slice(rows);
                            Ok(())
                        })
                    })
                    .expect("drawn");
                assert!(
                    bytes == whole.as_raw().as_slice(),
                    "bands of {band}, {threads} threads"
                );
            }
        }
    }

    #[test]
    fn empty_and_degenerate_meshes_give_blank_images() {
        let opts = PreviewOptions::default();
        let img = render_preview(
            None,
            [0.0; 4],
            PreviewMesh::new(&[], &[]),
            DVec2::ZERO,
            &opts,
        );
        assert_eq!(img.width(), 1600);
        assert!(img.pixels().all(|p| p.0 == PAPER));

        let pts = vec![DVec2::new(1.0, 1.0); 4];
        let img = render_preview(
            None,
            [0.0; 4],
            PreviewMesh::new(&pts, &[[0, 1, 2, 3]]),
            DVec2::ZERO,
            &opts,
        );
        assert!(img.pixels().all(|p| p.0 == PAPER));

        // Out-of-range indices only: nothing valid to draw.
        let img = render_preview(
            None,
            [0.0; 4],
            PreviewMesh::new(&pts, &[[0, 1, 2, 9]]),
            DVec2::ZERO,
            &opts,
        );
        assert!(img.pixels().all(|p| p.0 == PAPER));
    }

    /// Four pixels of one grey blend, at any tap weights, to within one
    /// level of the grey the table holds: the blend's rounding can tip a
    /// grey whose fade ends in exactly .5 (160 → 226.5) either way, and
    /// the table fades the exact grey, so a flat fill stays flat.
    #[test]
    fn flat_samples_fade_to_the_table_grey() {
        let weights: Vec<f64> = (0..=64).map(|k| f64::from(k) / 64.0 * 0.999_999).collect();
        for g in 0..=255u8 {
            let rows: [&[u8]; 2] = [&[g, g], &[g, g]];
            for &u in &weights {
                let tx = Tap { lo: 0, hi: 1, t: u };
                assert_eq!(Background::one_grey(rows, &tx), Some(g));
                for &v in &weights {
                    let ty = Tap { lo: 0, hi: 1, t: v };
                    let blended = faded(Background::sample(rows, &tx, &ty));
                    let table = faded(f64::from(g));
                    assert!(blended.abs_diff(table) <= 1, "grey {g} at ({u}, {v})");
                }
            }
        }
        let uneven: [&[u8]; 2] = [&[10, 10], &[10, 11]];
        assert_eq!(
            Background::one_grey(
                uneven,
                &Tap {
                    lo: 0,
                    hi: 1,
                    t: 0.5
                }
            ),
            None
        );
    }

    #[test]
    fn background_and_odd_inputs_do_not_panic() {
        let (pts, mut quads) = grid(20);
        quads.push([0, 1, 2, 1_000_000]); // invalid cell, skipped
        let bg = GrayImage::from_fn(64, 64, |i, j| {
            image::Luma([if i + j < 64 { 0 } else { 255 }])
        });
        let opts = PreviewOptions {
            width: 300,
            inset_fraction: 0.4,
            inset_half_height: Some(1.5),
        };
        let img = render_preview(
            Some(&bg),
            [0.0, 0.0, 20.0, 20.0],
            PreviewMesh::new(&pts, &quads),
            DVec2::new(19.5, 0.5),
            &opts,
        );
        assert_eq!(img.width(), 300);
        // The drawing's black half shows faded to 255 − 255 · 0.3 = 178.5,
        // rounded half up; the paper is white.
        let faded = [179, 179, 179];
        assert!(img.pixels().any(|p| p.0 == faded), "no faded drawing");
        // Focus far outside, NaN focus, tall mesh.
        let tall: Vec<DVec2> = pts
            .iter()
            .map(|p| DVec2::new(p.x * 0.01, p.y * 5.0))
            .collect();
        for focus in [DVec2::new(1e9, -1e9), DVec2::NAN] {
            let img = render_preview(
                None,
                [0.0; 4],
                PreviewMesh::new(&tall, &quads),
                focus,
                &opts,
            );
            assert_eq!(img.width(), 300);
            assert!(img.height() <= 600 + 20);
        }
    }

    #[test]
    fn unique_edges_match_a_map_of_all_quad_sides() {
        // Two quads sharing an edge, one with a repeated corner (a collapsed
        // side is not an edge), one pointing past the points (skipped).
        let points: Vec<DVec2> = [
            (0.0, 0.0),
            (1.0, 0.0),
            (2.0, 0.0),
            (0.0, 1.0),
            (1.0, 1.0),
            (2.0, 3.0),
        ]
        .map(|(x, y)| DVec2::new(x, y))
        .to_vec();
        let quads = vec![[0, 1, 4, 3], [1, 2, 5, 4], [4, 5, 5, 3], [0, 1, 9, 3]];
        let got = listed_edges(&points, &quads);
        assert_eq!(got, edges_by_map(&points, &quads));
        assert!(
            got.iter().any(|&(e, _)| e == (1, 4)),
            "the shared edge is listed once"
        );
    }

    /// [`unique_edges`] flattened to ((a, b), thickness).
    fn listed_edges(points: &[DVec2], quads: &[[u32; 4]]) -> Vec<((u32, u32), f32)> {
        let around = PointQuads::of_quads(points.len(), quads);
        unique_edges(points, quads, &around)
            .iter()
            .flatten()
            .map(|e| ((e.a, e.b), e.thickness))
            .collect()
    }

    /// The edges of the valid quads from an ordered map of all their sides.
    fn edges_by_map(points: &[DVec2], quads: &[[u32; 4]]) -> Vec<((u32, u32), f32)> {
        let mut want: std::collections::BTreeMap<(u32, u32), f32> = Default::default();
        for q in quads
            .iter()
            .filter(|q| q.iter().all(|&i| (i as usize) < points.len()))
        {
            let h = quad_thickness(&q.map(|i| points[i as usize])) as f32;
            for k in 0..4 {
                let (a, b) = (q[k], q[(k + 1) % 4]);
                if a != b {
                    let e = want.entry((a.min(b), a.max(b))).or_insert(h);
                    *e = e.min(h);
                }
            }
        }
        want.into_iter().collect()
    }

    proptest::proptest! {
        /// Random quads over a few points, corners repeated or past the
        /// points: the same edges and thicknesses as the ordered map.
        #[test]
        fn unique_edges_are_those_of_an_ordered_map(
            coords in proptest::collection::vec((0.0f64..10.0, 0.0f64..10.0), 1..30),
            quads in proptest::collection::vec(proptest::array::uniform4(0u32..34), 0..40),
        ) {
            let points: Vec<DVec2> = coords.iter().map(|&(x, y)| DVec2::new(x, y)).collect();
            proptest::prop_assert_eq!(listed_edges(&points, &quads), edges_by_map(&points, &quads));
        }
    }

    #[test]
    fn clip_segment_keeps_the_part_inside() {
        let c = ClipRect {
            lo: DVec2::ZERO,
            hi: DVec2::splat(10.0),
        };
        let (a, b) = c
            .clip_segment(DVec2::new(-5.0, 5.0), DVec2::new(15.0, 5.0))
            .unwrap();
        assert_eq!((a, b), (DVec2::new(0.0, 5.0), DVec2::new(10.0, 5.0)));
        assert!(c
            .clip_segment(DVec2::new(-5.0, -1.0), DVec2::new(15.0, -1.0))
            .is_none());
        // A segment inside is kept whole; one along the border stays.
        let (p, q) = (DVec2::new(1.0, 2.0), DVec2::new(3.0, 4.0));
        assert_eq!(c.clip_segment(p, q), Some((p, q)));
        let (p, q) = (DVec2::new(0.0, -3.0), DVec2::new(0.0, 13.0));
        assert_eq!(
            c.clip_segment(p, q),
            Some((DVec2::ZERO, DVec2::new(0.0, 10.0)))
        );
    }
}
