//! Stage 2 — clean-up and the starting quadtree level.
//!
//! Specks are removed first so that they do not force the finest level: the
//! fluid keeps only its main connected region (the largest one touching the
//! image frame, else the largest) and enclosed fluid pockets are filled as
//! solid; solid components whose bounding box is smaller than
//! `min_feature_px` are turned into fluid. Each removal is a warning that
//! says where. Then the coarsest cell size h = 2^L pixels is chosen whose
//! grid keeps the topology of the pixel image: the same number of fluid
//! (4-connected) and solid (8-connected) components, no saddle cell and no
//! cell edge crossed by the contour more than once.

use crate::error::shown;
use crate::field::{Field, SignBits};
use crate::ArchmeshError;
use rayon::prelude::*;

/// Options of stage 2.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LevelOptions {
    /// Solid specks whose bounding box is smaller than this (pixels) in both
    /// directions are removed. Default 3 px.
    pub min_feature_px: f64,
    /// Force the starting level: cell size h = 2^level pixels. Default: auto.
    pub level: Option<u32>,
    /// Force the starting cell size in metres (overrides `level`). Default: auto.
    pub cell_size: Option<f64>,
    /// The coarsest cell allowed, in pixels, when choosing automatically.
    /// Default 64 px.
    pub max_cell_px: f64,
}

impl Default for LevelOptions {
    fn default() -> Self {
        LevelOptions {
            min_feature_px: 3.0,
            level: None,
            cell_size: None,
            max_cell_px: 64.0,
        }
    }
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct LevelResult {
    /// Starting cell size in pixels.
    pub cell_px: f64,
    /// Quadtree level (h = 2^level px) when h is a power of two.
    pub level: Option<u32>,
    /// Whether the chosen grid keeps the pixel image's topology.
    pub topology_preserved: bool,
    pub fluid_components: usize,
    pub solid_components: usize,
    /// Pixels changed by the clean-up.
    pub pixels_changed: usize,
    pub warnings: Vec<String>,
}

/// Runs the clean-up (modifying `field`) and picks the cell size. The
/// signs of the chosen grid come back too: the topology check sampled the
/// whole field on them, and the contouring starts from the same signs.
pub fn choose_level(
    field: &mut Field,
    opts: &LevelOptions,
) -> Result<(LevelResult, GridSigns), ArchmeshError> {
    check(opts, field)?;
    let mut warnings = Vec::new();
    let (pixels_changed, fluid_before, solid_before) =
        remove_specks(field, opts.min_feature_px, &mut warnings);
    // Unchanged pixels keep their components: count again only after a flip.
    let (fluid_components, solid_components) = if pixels_changed == 0 {
        (fluid_before, solid_before)
    } else {
        let fluid = fluid_cells(field);
        let (w, h) = (field.width, field.height);
        (
            count_components(&fluid, w, h, true),
            count_components(&fluid, w, h, false),
        )
    };
    let forced = forced_cell(opts, field);
    let bits = field.sign_bits();
    let regions = (fluid_components, solid_components);
    let (grid, topology_preserved) = match forced {
        Some(c) => {
            let grid = GridSigns::new(field, c);
            let keeps = signs_keep_topology(field, &bits, &grid, regions);
            (grid, keeps)
        }
        None => auto_cell(field, &bits, opts.max_cell_px, regions),
    };
    drop(bits);
    let cell_px = grid.h;
    if let Some([(i, j), (k, l)]) = frame_strip_lost(&grid) {
        let at = (point(i, j, cell_px) + point(k, l, cell_px)) * 0.5 * field.pixel_size;
        warnings.push(format!(
            "the {cell_px} px starting grid loses the fluid between the image frame and a wall near ({}, {}) m, thinner there than a starting cell; set a smaller cell_size or level",
            shown(at.x), shown(at.y)
        ));
    } else if !topology_preserved {
        warnings.push(format!(
            "the {cell_px} px starting grid does not keep the drawing's topology ({fluid_components} fluid / {solid_components} solid regions); thin features or pinches will be simplified"
        ));
    }
    let level = (cell_px.fract() == 0.0 && (cell_px as u64).is_power_of_two())
        .then(|| cell_px.log2().round() as u32);
    let result = LevelResult {
        cell_px,
        level,
        topology_preserved,
        fluid_components,
        solid_components,
        pixels_changed,
        warnings,
    };
    Ok((result, grid))
}

fn check(opts: &LevelOptions, field: &Field) -> Result<(), ArchmeshError> {
    let bad = |key: &str, why: String| {
        Err(ArchmeshError::Option {
            key: key.into(),
            why,
        })
    };
    if !(opts.min_feature_px.is_finite() && opts.min_feature_px >= 0.0) {
        return bad(
            "min_feature_px",
            format!(
                "{} must be a finite number of pixels ≥ 0",
                opts.min_feature_px
            ),
        );
    }
    if !(opts.max_cell_px.is_finite() && opts.max_cell_px >= 1.0) {
        return bad(
            "max_cell_px",
            format!("{} must be a number of pixels ≥ 1", opts.max_cell_px),
        );
    }
    if let Some(l) = opts.level {
        if l > 12 {
            return bad(
                "level",
                format!("{l} gives cells of 2^{l} pixels; use a level from 0 to 12"),
            );
        }
    }
    if let Some(c) = opts.cell_size {
        let px = c / field.pixel_size;
        let limit = field.width.min(field.height) as f64 / 2.0;
        if !(c.is_finite() && px >= 0.25 && px <= limit) {
            return bad("cell_size", format!("{} m is {} pixels; give a size between 0.25 px and {limit} px (half the image's smaller side)", shown(c), shown(px)));
        }
    }
    Ok(())
}

fn forced_cell(opts: &LevelOptions, field: &Field) -> Option<f64> {
    let limit = (field.width.min(field.height) as f64 / 2.0).max(1.0);
    if let Some(c) = opts.cell_size {
        return Some(c / field.pixel_size);
    }
    opts.level.map(|l| ((1u64 << l) as f64).min(limit))
}

/// The coarsest power-of-two grid that keeps the topology, with its signs;
/// the 1 px grid (and whether it keeps it) if none does.
fn auto_cell(
    field: &Field,
    bits: &SignBits,
    max_cell: f64,
    regions: (usize, usize),
) -> (GridSigns, bool) {
    // At least 24 cells across the smaller image side, so that the walls are
    // resolved geometrically, not only topologically.
    let limit = (field.width.min(field.height) as f64 / 24.0)
        .min(max_cell)
        .max(1.0);
    let mut level = limit.log2().floor() as i32;
    while level > 0 {
        let grid = GridSigns::new(field, (1u64 << level) as f64);
        if signs_keep_topology(field, bits, &grid, regions) {
            return (grid, true);
        }
        level -= 1;
    }
    let grid = GridSigns::new(field, 1.0);
    let keeps = signs_keep_topology(field, bits, &grid, regions);
    (grid, keeps)
}

/// Starting cells of `h` pixels that cover `pixels` (at least 2). A
/// quotient a rounding above a whole number counts as that number: 714 px
/// on 2.8 px cells is 255.00000000000003 in floating point, and a 256th
/// column of cells 3e-14 px wide beyond the image, clamped to its edge,
/// left the cells before it off the frame, untagged on the boundary, and
/// the clean-up layer's walk of the boundary ran off its ring (a random
/// skyline of seed 160 on 2.8 m cells panicked).
fn cells_across(pixels: usize, h: f64) -> usize {
    let exact = pixels as f64 / h;
    let whole = exact.round();
    let n = if (exact - whole).abs() <= 1e-9 * whole.max(1.0) {
        whole
    } else {
        exact.ceil()
    };
    (n as usize).max(2)
}

/// The sign of F − α at the grid points (i·h, j·h), i ∈ 0..=nx, j ∈ 0..=ny.
#[derive(Debug, Clone)]
pub struct GridSigns {
    pub nx: usize,
    pub ny: usize,
    pub h: f64,
    pub fluid: Vec<bool>,
}

impl GridSigns {
    pub fn new(field: &Field, h: f64) -> Self {
        let nx = cells_across(field.width, h);
        let ny = cells_across(field.height, h);
        let mut fluid = vec![false; (nx + 1) * (ny + 1)];
        fluid
            .par_chunks_mut(nx + 1)
            .enumerate()
            .for_each(|(j, row)| {
                for (i, f) in row.iter_mut().enumerate() {
                    *f = field.sample(point(i, j, h)) >= 0.0;
                }
            });
        GridSigns { nx, ny, h, fluid }
    }
    #[inline]
    pub fn at(&self, i: usize, j: usize) -> bool {
        self.fluid[j * (self.nx + 1) + i]
    }
}

#[inline]
pub fn point(i: usize, j: usize, h: f64) -> glam::DVec2 {
    glam::DVec2::new(i as f64 * h, j as f64 * h)
}

pub fn grid_keeps_topology(field: &Field, h: f64, fluid: usize, solid: usize) -> bool {
    let grid = GridSigns::new(field, h);
    signs_keep_topology(field, &field.sign_bits(), &grid, (fluid, solid))
}

/// [`grid_keeps_topology`] on grid signs already sampled, with the pixels'
/// signs as bits; `regions` are the drawing's fluid and solid components.
fn signs_keep_topology(
    field: &Field,
    bits: &SignBits,
    g: &GridSigns,
    (fluid, solid): (usize, usize),
) -> bool {
    let (gw, gh) = (g.nx + 1, g.ny + 1);
    if has_saddle(g) || frame_strip_lost(g).is_some() || edges_cross_twice(field, bits, g) {
        return false;
    }
    count_components(&g.fluid, gw, gh, true) == fluid
        && count_components(&g.fluid, gw, gh, false) == solid
}

/// The first grid point on the frame that is fluid while its neighbour
/// inwards (across the frame side) is solid, as [frame (i, j), inner
/// (i, j)]: the fluid between
/// that frame side and a wall is thinner than a cell there, and no quad
/// covers it, since quads come from the grid points inside the frame and
/// a frame cell's one vertex is on the frame. As a thin channel between
/// two walls crosses a cell edge twice, the frame and the wall here cross
/// it once each: the topology check counts it so, and a finer grid is
/// taken. (A 12.8 m grid on the Reichstag, whose facade stands 10 m from
/// the upstream frame, dropped that 10 × 24 m strip of air, and the check
/// had passed.)
pub fn frame_strip_lost(g: &GridSigns) -> Option<[(usize, usize); 2]> {
    let lost = |(i, j): (usize, usize), (k, l): (usize, usize)| g.at(i, j) && !g.at(k, l);
    let (nx, ny) = (g.nx, g.ny);
    let sides = (0..=ny)
        .flat_map(|j| [((0, j), (1, j)), ((nx, j), (nx - 1, j))])
        .chain((0..=nx).flat_map(|i| [((i, 0), (i, 1)), ((i, ny), (i, ny - 1))]));
    sides
        .filter(|&(p, q)| lost(p, q))
        .map(|(p, q)| [p, q])
        .next()
}

fn has_saddle(g: &GridSigns) -> bool {
    (0..g.ny).any(|j| {
        (0..g.nx).any(|i| {
            let (a, b, c, d) = (
                g.at(i, j),
                g.at(i + 1, j),
                g.at(i + 1, j + 1),
                g.at(i, j + 1),
            );
            a == c && b == d && a != b
        })
    })
}

/// True if some grid edge changes sign more than once when F is sampled at
/// pixel spacing along it (a feature thinner than the cell crosses it).
fn edges_cross_twice(field: &Field, bits: &SignBits, g: &GridSigns) -> bool {
    let steps = g.h.ceil().max(1.0) as usize;
    let one_sign = |a: glam::DVec2, b: glam::DVec2| {
        let (cols, rows) = field.footprint(a.min(b), a.max(b));
        bits.share_sign(cols, rows)
    };
    let crosses_twice = |a: glam::DVec2, b: glam::DVec2| {
        // Most edges lie in one material: a few sign reads settle them.
        if one_sign(a, b) {
            return false;
        }
        let mut changes = 0;
        let mut prev = field.sample(a) >= 0.0;
        for s in 1..=steps {
            let cur = field.sample(a.lerp(b, s as f64 / steps as f64)) >= 0.0;
            changes += (cur != prev) as usize;
            prev = cur;
        }
        changes > 1
    };
    (0..=g.ny).into_par_iter().any(|j| {
        (0..=g.nx).any(|i| {
            let p = point(i, j, g.h);
            (i < g.nx && crosses_twice(p, point(i + 1, j, g.h)))
                || (j < g.ny && crosses_twice(p, point(i, j + 1, g.h)))
        })
    })
}

/// Connected components of `want`-valued cells: 4-connected for fluid,
/// 8-connected for solid (the pairing that makes a binary image's topology
/// well defined). Dense labels per cell (`u32::MAX` elsewhere).
pub fn label_components(cells: &[bool], w: usize, h: usize, want: bool) -> (Vec<u32>, usize) {
    let runs = label_runs(cells, w, h, want);
    let mut label = vec![u32::MAX; cells.len()];
    for (r, &l) in runs.runs.iter().zip(&runs.label) {
        label[r.y * w + r.start..r.y * w + r.end].fill(l);
    }
    (label, runs.count)
}

/// The components as labelled runs: an image of tens of millions of pixels
/// has a few runs per row, so per-pixel label arrays (4 bytes a pixel) are
/// never needed to count, measure or flip components.
struct RunLabels {
    runs: Vec<Run>,
    /// Component of each run, numbered in order of each component's first
    /// pixel in raster order.
    label: Vec<u32>,
    count: usize,
}

fn label_runs(cells: &[bool], w: usize, h: usize, want: bool) -> RunLabels {
    let eight = !want;
    let runs = row_runs(cells, w, h, want);
    let mut parent: Vec<u32> = (0..runs.len() as u32).collect();
    // Runs of consecutive rows that touch (4-connected: overlap; 8-connected:
    // overlap or meet at a corner) are one component.
    let reach = usize::from(eight);
    let mut prev = 0..0;
    let mut k = 0;
    for y in 0..h {
        let row_start = k;
        while k < runs.len() && runs[k].y == y {
            k += 1;
        }
        let mut j = prev.start;
        for i in row_start..k {
            let r = runs[i];
            while j < prev.end && runs[j].end + reach <= r.start {
                j += 1;
            }
            let mut m = j;
            while m < prev.end && runs[m].start < r.end + reach {
                union(&mut parent, i as u32, m as u32);
                m += 1;
            }
        }
        prev = row_start..k;
    }
    let mut label_of_root = vec![u32::MAX; runs.len()];
    let mut count = 0u32;
    let label = (0..runs.len())
        .map(|i| {
            let root = find(&mut parent, i as u32) as usize;
            if label_of_root[root] == u32::MAX {
                label_of_root[root] = count;
                count += 1;
            }
            label_of_root[root]
        })
        .collect();
    RunLabels {
        runs,
        label,
        count: count as usize,
    }
}

/// A horizontal run of equal cells: row `y`, columns `start..end`.
#[derive(Clone, Copy)]
struct Run {
    y: usize,
    start: usize,
    end: usize,
}

/// The runs of `want` cells, row by row (rows found in parallel, joined in
/// row order).
fn row_runs(cells: &[bool], w: usize, h: usize, want: bool) -> Vec<Run> {
    let per_row: Vec<Vec<Run>> = (0..h)
        .into_par_iter()
        .map(|y| {
            let row = &cells[y * w..(y + 1) * w];
            let mut runs = Vec::new();
            let mut x = 0;
            while x < w {
                if row[x] != want {
                    x += 1;
                    continue;
                }
                let start = x;
                while x < w && row[x] == want {
                    x += 1;
                }
                runs.push(Run { y, start, end: x });
            }
            runs
        })
        .collect();
    per_row.concat()
}

fn find(parent: &mut [u32], mut a: u32) -> u32 {
    while parent[a as usize] != a {
        let up = parent[parent[a as usize] as usize];
        parent[a as usize] = up;
        a = up;
    }
    a
}

/// Joins two sets; the smaller index becomes the root, so the result does
/// not depend on the order of the unions.
fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        let (lo, hi) = (ra.min(rb), ra.max(rb));
        parent[hi as usize] = lo;
    }
}

fn count_components(cells: &[bool], w: usize, h: usize, want: bool) -> usize {
    label_runs(cells, w, h, want).count
}

#[derive(Clone, Copy)]
struct ComponentInfo {
    area: usize,
    touches_frame: bool,
    bbox: [usize; 4],
}

fn component_info(labels: &RunLabels, w: usize, h: usize) -> Vec<ComponentInfo> {
    let mut info = vec![
        ComponentInfo {
            area: 0,
            touches_frame: false,
            bbox: [usize::MAX, usize::MAX, 0, 0]
        };
        labels.count
    ];
    for (r, &l) in labels.runs.iter().zip(&labels.label) {
        let c = &mut info[l as usize];
        c.area += r.end - r.start;
        c.touches_frame |= r.start == 0 || r.y == 0 || r.end == w || r.y + 1 == h;
        c.bbox = [
            c.bbox[0].min(r.start),
            c.bbox[1].min(r.y),
            c.bbox[2].max(r.end - 1),
            c.bbox[3].max(r.y),
        ];
    }
    info
}

/// Flips pixels of unwanted components; returns how many changed and the
/// fluid and solid component counts before the change.
fn remove_specks(
    field: &mut Field,
    min_feature: f64,
    warnings: &mut Vec<String>,
) -> (usize, usize, usize) {
    let (w, h) = (field.width, field.height);
    let fluid = fluid_cells(field);
    let fluid_runs = label_runs(&fluid, w, h, true);
    let fcount = fluid_runs.count;
    let finfo = component_info(&fluid_runs, w, h);
    let main =
        (0..fcount).max_by_key(|&c| (finfo[c].touches_frame, finfo[c].area, std::cmp::Reverse(c)));
    let mut drop_fluid = vec![false; fcount];
    for c in 0..fcount {
        if Some(c) != main {
            drop_fluid[c] = true;
            note(
                warnings,
                "fluid pocket not connected to the main flow region filled as solid",
                &finfo[c],
                field.pixel_size,
                h,
            );
        }
    }
    let solid_runs = label_runs(&fluid, w, h, false);
    let scount = solid_runs.count;
    let sinfo = component_info(&solid_runs, w, h);
    let drop_solid: Vec<bool> = sinfo
        .iter()
        .map(|c| {
            !c.touches_frame
                && ((c.bbox[2] + 1 - c.bbox[0]) as f64) < min_feature
                && ((c.bbox[3] + 1 - c.bbox[1]) as f64) < min_feature
        })
        .collect();
    for (c, info) in sinfo.iter().enumerate() {
        if drop_solid[c] {
            note(
                warnings,
                "solid speck smaller than min_feature_px removed",
                info,
                field.pixel_size,
                h,
            );
        }
    }
    let mut changed = 0;
    for (labels, drop, value) in [
        (&fluid_runs, &drop_fluid, -127.0),
        (&solid_runs, &drop_solid, 127.0),
    ] {
        for (r, &l) in labels.runs.iter().zip(&labels.label) {
            if drop[l as usize] {
                field.fill(r.y * w + r.start..r.y * w + r.end, value);
                changed += r.end - r.start;
            }
        }
    }
    (changed, fcount, scount)
}

/// Per pixel, whether it is fluid (F ≥ α).
fn fluid_cells(field: &Field) -> Vec<bool> {
    field.fluid_mask()
}

fn note(warnings: &mut Vec<String>, what: &str, c: &ComponentInfo, px: f64, h: usize) {
    const MAX_LISTED: usize = 20;
    if warnings.len() == MAX_LISTED {
        warnings.push("further clean-up warnings omitted".into());
    }
    if warnings.len() > MAX_LISTED {
        return;
    }
    // Report in image pixels (row 0 at the top) and in metres (y up).
    let (x0, x1) = (c.bbox[0], c.bbox[2]);
    let (row0, row1) = (h - 1 - c.bbox[3], h - 1 - c.bbox[1]);
    warnings.push(format!(
        "{what}: {} px at columns {x0}–{x1}, rows {row0}–{row1} (x {:.3}–{:.3} m, y {:.3}–{:.3} m)",
        c.area,
        x0 as f64 * px,
        (x1 + 1) as f64 * px,
        c.bbox[1] as f64 * px,
        (c.bbox[3] + 1) as f64 * px
    ));
}

#[cfg(test)]
mod tests {
    use super::{cells_across, label_components};
    use proptest::prelude::*;

    #[test]
    fn cells_across_counts_a_rounding_above_a_whole_number_as_that_number() {
        assert_eq!(
            cells_across(714, 2.8),
            255,
            "714 / 2.8 = 255.00000000000003"
        );
        assert_eq!(cells_across(84, 2.8), 30, "30.000000000000004");
        assert_eq!(cells_across(118, 2.8), 43, "42.14: a partial row counts");
        assert_eq!(cells_across(64, 4.0), 16);
        assert_eq!(cells_across(65, 4.0), 17);
        assert_eq!(cells_across(3, 4.0), 2, "at least 2");
    }

    /// The plain flood fill the run-based labelling replaced: the oracle.
    fn flood_labels(cells: &[bool], w: usize, h: usize, want: bool) -> (Vec<u32>, usize) {
        let mut label = vec![u32::MAX; cells.len()];
        let mut count = 0u32;
        let steps: &[(isize, isize)] = if want {
            &[(1, 0), (-1, 0), (0, 1), (0, -1)]
        } else {
            &[
                (1, 0),
                (-1, 0),
                (0, 1),
                (0, -1),
                (1, 1),
                (1, -1),
                (-1, 1),
                (-1, -1),
            ]
        };
        for start in 0..cells.len() {
            if cells[start] != want || label[start] != u32::MAX {
                continue;
            }
            label[start] = count;
            let mut stack = vec![start];
            while let Some(k) = stack.pop() {
                let (x, y) = ((k % w) as isize, (k / w) as isize);
                for (dx, dy) in steps {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                        continue;
                    }
                    let n = ny as usize * w + nx as usize;
                    if cells[n] == want && label[n] == u32::MAX {
                        label[n] = count;
                        stack.push(n);
                    }
                }
            }
            count += 1;
        }
        (label, count as usize)
    }

    proptest! {
        /// Same labels, numbered the same way, as the flood fill, for both
        /// connectivities.
        #[test]
        fn runs_label_like_the_flood_fill(
            (w, h, cells) in (1usize..24, 1usize..24)
                .prop_flat_map(|(w, h)| (Just(w), Just(h), proptest::collection::vec(any::<bool>(), w * h)))
        ) {
            for want in [true, false] {
                prop_assert_eq!(label_components(&cells, w, h, want), flood_labels(&cells, w, h, want));
            }
        }
    }

    #[test]
    fn diagonal_solids_join_and_diagonal_fluids_do_not() {
        // X . / . X : the solids (false) touch at a corner, the fluids too.
        let cells = [false, true, true, false];
        assert_eq!(label_components(&cells, 2, 2, false).1, 1);
        assert_eq!(label_components(&cells, 2, 2, true).1, 2);
    }
}
