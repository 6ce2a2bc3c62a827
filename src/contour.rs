//! Stage 3 — dual contouring on the uniform starting grid (Ju et al. 2002;
//! Zhang & Bajaj 2006).
//!
//! Grid points sit at (i·h, j·h); cells lie between them. Every cell with a
//! fluid grid point among its corners gets one vertex: the QEF minimiser of
//! Eq. (1) where the contour crosses the cell, its centre elsewhere. Every
//! fluid grid point strictly inside the image yields the quad of its four
//! cells' vertices, counter-clockwise. Cells touching the image frame keep
//! their vertex on the frame line (the QEF is solved along that line), so
//! the mesh boundary lies exactly on the frame where the fluid reaches it.

use crate::field::Field;
use crate::level::{label_components, point, GridSigns};
use crate::mesh::{PointTag, QuadMesh, Side};
use glam::{DMat2, DVec2};
use rayon::prelude::*;

/// Options of stage 3.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ContourOptions {
    /// Eigenvalues of AᵀA below this (normals are unit vectors) are
    /// truncated in the QEF pseudo-inverse, so that nearly parallel normals
    /// act as one line. Default 0.1.
    pub svd_threshold: f64,
}

impl Default for ContourOptions {
    fn default() -> Self {
        ContourOptions { svd_threshold: 0.1 }
    }
}

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct ContourResult {
    /// Grid cells in x and y.
    pub cells: [usize; 2],
    /// Grid points whose sign was flipped to resolve saddle (pinch) cells.
    pub saddles_resolved: usize,
    /// Fluid grid points dropped because they formed a region detached from the main one.
    pub detached_points: usize,
    pub warnings: Vec<String>,
}

/// Builds the uniform dual-contouring mesh on the grid `g` (its signs
/// sampled from `field`; cell size `g.h` pixels).
pub fn dual_contour(
    field: &Field,
    mut g: GridSigns,
    opts: &ContourOptions,
) -> (QuadMesh, ContourResult) {
    let h = g.h;
    let mut res = ContourResult {
        cells: [g.nx, g.ny],
        ..Default::default()
    };
    res.saddles_resolved = resolve_saddles(field, &mut g);
    res.detached_points = keep_main_region(&mut g);
    if res.saddles_resolved > 0 {
        res.warnings.push(format!(
            "{} grid points flipped to solid to open pinches (saddle cells) at the {h} px level",
            res.saddles_resolved
        ));
    }
    if res.detached_points > 0 {
        res.warnings.push(format!(
            "{} fluid grid points detached from the main flow region were dropped",
            res.detached_points
        ));
    }
    let edges = EdgeCrossings::new(field, &g);
    let builder = Builder {
        field,
        g: &g,
        h,
        opts,
        edges,
    };
    (builder.build(), res)
}

/// Whether grid point (i, j) yields a quad: fluid and strictly inside the image.
fn produces(g: &GridSigns, field: &Field, i: usize, j: usize) -> bool {
    i >= 1
        && j >= 1
        && i < g.nx
        && j < g.ny
        && (i as f64 * g.h) < field.width as f64
        && (j as f64 * g.h) < field.height as f64
        && g.at(i, j)
}

/// [`produces`] at every grid point, worked out once: each cell asked it
/// of its four corners, and each quad of its grid point again.
struct QuadPoints {
    row: usize,
    yields: Vec<bool>,
}

impl QuadPoints {
    fn new(g: &GridSigns, field: &Field) -> Self {
        let row = g.nx + 1;
        let mut yields = vec![false; row * (g.ny + 1)];
        yields.par_chunks_mut(row).enumerate().for_each(|(j, out)| {
            for (i, y) in out.iter_mut().enumerate() {
                *y = produces(g, field, i, j);
            }
        });
        QuadPoints { row, yields }
    }

    fn at(&self, i: usize, j: usize) -> bool {
        self.yields[j * self.row + i]
    }
}

/// The items of rows `0..rows` in row order, and where each row's begin
/// (`rows + 1` offsets). Built in parallel without a list per row: each
/// row counts its items, then writes them into its own slice of the
/// output (a collect of rows' lists took a quarter of the stage at 4.3M
/// quads, in its joins and copies).
fn by_rows<T, I>(rows: usize, items: impl Fn(usize) -> I + Sync) -> (Vec<T>, Vec<usize>)
where
    T: Copy + Default + Send + Sync,
    I: Iterator<Item = T>,
{
    let counts: Vec<usize> = (0..rows)
        .into_par_iter()
        .map(|j| items(j).count())
        .collect();
    let mut starts = Vec::with_capacity(rows + 1);
    starts.push(0);
    for n in &counts {
        starts.push(starts[starts.len() - 1] + n);
    }
    let mut out = vec![T::default(); starts[rows]];
    let mut slices = Vec::with_capacity(rows);
    let mut rest = out.as_mut_slice();
    for &n in &counts {
        let (row, tail) = rest.split_at_mut(n);
        slices.push(row);
        rest = tail;
    }
    slices.into_par_iter().enumerate().for_each(|(j, row)| {
        let mut filled = 0;
        for (slot, item) in row.iter_mut().zip(items(j)) {
            *slot = item;
            filled += 1;
        }
        // `items` must give a row the same items both times.
        debug_assert_eq!(filled, row.len(), "row {j}");
    });
    (out, starts)
}

/// A saddle cell (fluid on one diagonal, solid on the other) would make the
/// mesh touch itself at one vertex. The weaker fluid corner becomes solid,
/// which closes the pinch on the solid side; repeated until none is left.
fn resolve_saddles(field: &Field, g: &mut GridSigns) -> usize {
    // Most grids have no saddle cell: a parallel look says so, and the
    // serial passes below (whose first would change nothing) are skipped.
    let saddle = |i: usize, j: usize| {
        let s = [
            g.at(i, j),
            g.at(i + 1, j),
            g.at(i + 1, j + 1),
            g.at(i, j + 1),
        ];
        s[0] == s[2] && s[1] == s[3] && s[0] != s[1]
    };
    if !(0..g.ny)
        .into_par_iter()
        .any(|j| (0..g.nx).any(|i| saddle(i, j)))
    {
        return 0;
    }
    let mut flipped = 0;
    for _pass in 0..64 {
        let mut changed = false;
        for j in 0..g.ny {
            for i in 0..g.nx {
                let c = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
                let s = c.map(|(a, b)| g.at(a, b));
                if !(s[0] == s[2] && s[1] == s[3] && s[0] != s[1]) {
                    continue;
                }
                let fluid = if s[0] { [c[0], c[2]] } else { [c[1], c[3]] };
                let value = |p: (usize, usize)| field.sample(point(p.0, p.1, g.h));
                let weaker = if value(fluid[0]) <= value(fluid[1]) {
                    fluid[0]
                } else {
                    fluid[1]
                };
                g.fluid[weaker.1 * (g.nx + 1) + weaker.0] = false;
                flipped += 1;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    flipped
}

/// Keeps the largest 4-connected set of quad-producing fluid points.
fn keep_main_region(g: &mut GridSigns) -> usize {
    let (w, hh) = (g.nx + 1, g.ny + 1);
    // Row by row: the column and row come with the position. Serial, with
    // a remainder and a quotient per point, this made the whole function
    // 44 ms instead of 35 at the Reichstag's 0.035 m grid.
    let mut inner = vec![false; w * hh];
    inner.par_chunks_mut(w).enumerate().for_each(|(j, row)| {
        for (i, x) in row.iter_mut().enumerate() {
            *x = g.fluid[j * w + i] && i >= 1 && j >= 1 && i < g.nx && j < g.ny;
        }
    });
    let (label, count) = label_components(&inner, w, hh, true);
    if count <= 1 {
        return 0;
    }
    let mut area = vec![0usize; count];
    for &l in &label {
        if l != u32::MAX {
            area[l as usize] += 1;
        }
    }
    let main = (0..count)
        .max_by_key(|&c| (area[c], std::cmp::Reverse(c)))
        .unwrap_or(0) as u32;
    let mut dropped = 0;
    for (k, &l) in label.iter().enumerate() {
        if l != u32::MAX && l != main {
            g.fluid[k] = false;
            dropped += 1;
        }
    }
    dropped
}

struct Builder<'a> {
    field: &'a Field,
    g: &'a GridSigns,
    h: f64,
    opts: &'a ContourOptions,
    /// The crossings of the grid's edges, each worked out once.
    edges: EdgeCrossings,
}

impl Builder<'_> {
    fn build(&self) -> QuadMesh {
        let nx = self.g.nx;
        let yields = QuadPoints::new(self.g, self.field);
        // Active cells, ascending: some corner produces a quad.
        let active = |i: usize, j: usize| {
            yields.at(i, j) || yields.at(i + 1, j) || yields.at(i, j + 1) || yields.at(i + 1, j + 1)
        };
        let (active_cells, row_starts) = by_rows(self.g.ny, |j| {
            (0..nx)
                .filter(move |&i| active(i, j))
                .map(move |i| j * nx + i)
        });
        // Each cell row numbers its own active cells, from its first one's rank.
        let mut index = vec![u32::MAX; nx * self.g.ny];
        index
            .par_chunks_mut(nx)
            .zip(row_starts.par_windows(2))
            .for_each(|(row, range)| {
                for (n, &k) in (range[0]..range[1]).zip(&active_cells[range[0]..range[1]]) {
                    row[k % nx] = n as u32;
                }
            });
        // Unzipped by rayon, in order: a serial unzip of the placed
        // vertices was a twelfth of the stage.
        let (points, tags) = active_cells
            .par_iter()
            .map(|&k| self.vertex(k % nx, k / nx))
            .unzip();
        let quads = self.quads(&index, &yields);
        QuadMesh {
            points,
            tags,
            quads,
        }
    }

    /// One quad per producing grid point, in grid-row order.
    fn quads(&self, index: &[u32], yields: &QuadPoints) -> Vec<[u32; 4]> {
        let nx = self.g.nx;
        let c = move |a: usize, b: usize| index[b * nx + a];
        // Grid row 0 produces none (`produces`); the guard says so before
        // `j - 1` is formed. `by_rows` never visits row ny.
        let (quads, _) = by_rows(self.g.ny, |j| {
            (1..nx)
                .filter(move |&i| j >= 1 && yields.at(i, j))
                .map(move |i| [c(i - 1, j - 1), c(i, j - 1), c(i, j), c(i - 1, j)])
        });
        quads
    }

    /// Crossing points and unit normals on the cell's four edges.
    fn crossings(&self, i: usize, j: usize) -> Vec<(DVec2, DVec2, usize)> {
        let corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
        // Empty (no allocation) for the many cells the contour does not cross.
        let mut out = Vec::new();
        for e in 0..4 {
            let (a, b) = (corners[e], corners[(e + 1) % 4]);
            if self.g.at(a.0, a.1) == self.g.at(b.0, b.1) {
                continue;
            }
            // Edges 0 and 1 run from their lower grid point, as the table's
            // crossings do; edges 2 and 3 run the other way.
            let forward = e < 2;
            let (p, n) = match self.edges.get(a.min(b), a.0 == b.0) {
                Some(c) if forward || c.ends_differ => (c.point, c.normal),
                _ => edge_crossing(self.field, self.g, a, b),
            };
            out.push((p, n.unwrap_or_else(|| edge_normal(e)), e));
        }
        out
    }

    /// Vertex of cell (i, j) and its tag.
    fn vertex(&self, i: usize, j: usize) -> (DVec2, PointTag) {
        let size = self.field.size();
        let lo = point(i, j, self.h).min(size);
        let hi = point(i + 1, j + 1, self.h).min(size);
        let mut tag = PointTag::INTERIOR;
        let mut fixed_x = None;
        let mut fixed_y = None;
        if i == 0 {
            tag = tag.with_side(Side::Left);
            fixed_x = Some(0.0);
        }
        if i + 1 == self.g.nx {
            tag = tag.with_side(Side::Right);
            fixed_x = Some(size.x);
        }
        if j == 0 {
            tag = tag.with_side(Side::Bottom);
            fixed_y = Some(0.0);
        }
        if j + 1 == self.g.ny {
            tag = tag.with_side(Side::Top);
            fixed_y = Some(size.y);
        }
        let xs = self.crossings(i, j);
        let centre = 0.5 * (lo + hi);
        // Frame-side edges in the local numbering: 0 bottom, 1 right, 2 top, 3 left.
        let on_frame_edge = |e: usize| match e {
            0 => j == 0,
            1 => i + 1 == self.g.nx,
            2 => j + 1 == self.g.ny,
            _ => i == 0,
        };
        let p = match (fixed_x, fixed_y) {
            (Some(x), Some(y)) => DVec2::new(x, y),
            (Some(x), None) => DVec2::new(
                x,
                qef_on_line(&xs, x, true)
                    .unwrap_or(centre.y)
                    .clamp(lo.y, hi.y),
            ),
            (None, Some(y)) => DVec2::new(
                qef_on_line(&xs, y, false)
                    .unwrap_or(centre.x)
                    .clamp(lo.x, hi.x),
                y,
            ),
            (None, None) if !xs.is_empty() => qef(&xs, self.opts.svd_threshold).clamp(lo, hi),
            (None, None) => centre,
        };
        if tag.frame == 0 {
            tag.wall = !xs.is_empty();
        } else {
            tag.wall = xs.iter().any(|x| on_frame_edge(x.2));
        }
        (p, tag)
    }
}

/// Grid point `q` in pixels, clamped to the image: where the crossings
/// start from and where their ends' signs are read.
fn grid_point(field: &Field, g: &GridSigns, q: (usize, usize)) -> DVec2 {
    point(q.0, q.1, g.h).clamp(DVec2::ZERO, field.size())
}

/// Where the contour crosses the grid edge from grid point `a` to `b`, and
/// its normal there (None where neither the contour's chord nor the
/// field's gradient gives one).
fn edge_crossing(
    field: &Field,
    g: &GridSigns,
    a: (usize, usize),
    b: (usize, usize),
) -> (DVec2, Option<DVec2>) {
    let p = field.crossing(grid_point(field, g, a), grid_point(field, g, b));
    let half = (0.25 * g.h).clamp(0.5, 3.0);
    let n = field.contour_normal(p, half).or_else(|| field.normal(p));
    (p, n)
}

/// A grid edge's crossing, worked out from its lower grid point.
#[derive(Debug, Clone, Copy)]
struct EdgeCrossing {
    point: DVec2,
    normal: Option<DVec2>,
    /// The field's signs differ at the edge's two ends. Bisection is then
    /// symmetric in its ends (the same midpoints, the same bracket), so
    /// the cell that runs the edge the other way gets the same bits; where
    /// they agree (a grid sign flipped by the saddles or the main region),
    /// the direction matters and that cell works its own out.
    ends_differ: bool,
}

/// The crossings of every grid edge whose grid signs differ, each worked
/// out once: the two cells that share an edge used to work out its
/// crossing and contour normal (eleven bisections) each. Per grid row `j`,
/// the horizontal edges (i, j)–(i + 1, j) and the vertical ones
/// (i, j)–(i, j + 1), each list ascending in i.
struct EdgeCrossings {
    horizontal: Vec<Vec<(u32, EdgeCrossing)>>,
    vertical: Vec<Vec<(u32, EdgeCrossing)>>,
}

impl EdgeCrossings {
    fn new(field: &Field, g: &GridSigns) -> Self {
        let crossing_of = |a: (usize, usize), b: (usize, usize)| {
            let fluid = |q: (usize, usize)| field.sample(grid_point(field, g, q)) >= 0.0;
            let (at, normal) = edge_crossing(field, g, a, b);
            EdgeCrossing {
                point: at,
                normal,
                ends_differ: fluid(a) != fluid(b),
            }
        };
        let row = |j: usize, vertical: bool| -> Vec<(u32, EdgeCrossing)> {
            let (last, step) = if vertical {
                (g.nx, (0, 1))
            } else {
                (g.nx - 1, (1, 0))
            };
            if vertical && j >= g.ny {
                return Vec::new();
            }
            (0..=last)
                .filter_map(|i| {
                    let (a, b) = ((i, j), (i + step.0, j + step.1));
                    (g.at(a.0, a.1) != g.at(b.0, b.1)).then(|| (i as u32, crossing_of(a, b)))
                })
                .collect()
        };
        let rows = |vertical: bool| {
            (0..=g.ny)
                .into_par_iter()
                .map(|j| row(j, vertical))
                .collect()
        };
        EdgeCrossings {
            horizontal: rows(false),
            vertical: rows(true),
        }
    }

    /// The crossing of the edge from grid point `low` one step up (`vertical`)
    /// or right, if the edge's grid signs differ.
    fn get(&self, low: (usize, usize), vertical: bool) -> Option<&EdgeCrossing> {
        let rows = if vertical {
            &self.vertical
        } else {
            &self.horizontal
        };
        let row = rows.get(low.1)?;
        let k = row.binary_search_by_key(&(low.0 as u32), |c| c.0).ok()?;
        Some(&row[k].1)
    }
}

fn edge_normal(e: usize) -> DVec2 {
    [DVec2::Y, DVec2::NEG_X, DVec2::NEG_Y, DVec2::X][e]
}

/// Minimiser of Σ(nᵢ·(x − pᵢ))² by a truncated pseudo-inverse about the
/// mass point: exact at corners (rank 2), the mass point's foot on a
/// straight wall (rank 1).
pub fn qef(xs: &[(DVec2, DVec2, usize)], threshold: f64) -> DVec2 {
    let m = xs.iter().map(|x| x.0).sum::<DVec2>() / xs.len() as f64;
    let mut ata = DMat2::ZERO;
    let mut atb = DVec2::ZERO;
    for &(p, n, _) in xs {
        ata += DMat2::from_cols(n * n.x, n * n.y);
        atb += n * n.dot(p - m);
    }
    m + pseudo_inverse_sym(ata, threshold) * atb
}

/// Pseudo-inverse of a symmetric 2×2 matrix, eigenvalues below `threshold` dropped.
fn pseudo_inverse_sym(a: DMat2, threshold: f64) -> DMat2 {
    let (p, q, r) = (a.x_axis.x, a.x_axis.y, a.y_axis.y);
    let mean = 0.5 * (p + r);
    let d = (0.25 * (p - r) * (p - r) + q * q).sqrt();
    let (l1, l2) = (mean + d, mean - d);
    let v1 = if q.abs() > 1e-14 {
        DVec2::new(l1 - r, q).normalize()
    } else if p >= r {
        DVec2::X
    } else {
        DVec2::Y
    };
    let v2 = v1.perp();
    let mut inv = DMat2::ZERO;
    for (l, v) in [(l1, v1), (l2, v2)] {
        if l > threshold {
            inv += DMat2::from_cols(v * (v.x / l), v * (v.y / l));
        }
    }
    inv
}

/// The QEF restricted to the line x = c (`vertical`) or y = c: returns the
/// free coordinate, or `None` when the normals do not constrain it.
fn qef_on_line(xs: &[(DVec2, DVec2, usize)], c: f64, vertical: bool) -> Option<f64> {
    let (mut num, mut den) = (0.0, 0.0);
    for &(p, n, _) in xs {
        // Free coordinate t: n_t·t = n_t·p_t − n_c·(c − p_c).
        let (nt, nc, pt, pc) = if vertical {
            (n.y, n.x, p.y, p.x)
        } else {
            (n.x, n.y, p.x, p.y)
        };
        num += nt * (nt * pt - nc * (c - pc));
        den += nt * nt;
    }
    if den > 0.05 {
        return Some(num / den);
    }
    (!xs.is_empty()).then(|| {
        xs.iter()
            .map(|x| if vertical { x.0.y } else { x.0.x })
            .sum::<f64>()
            / xs.len() as f64
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// What a cell's crossings were before the table: each cell works out
    /// each of its edges itself, in its own direction.
    fn crossings_alone(b: &Builder, i: usize, j: usize) -> Vec<(DVec2, DVec2, usize)> {
        let corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
        (0..4)
            .filter_map(|e| {
                let (a, c) = (corners[e], corners[(e + 1) % 4]);
                (b.g.at(a.0, a.1) != b.g.at(c.0, c.1)).then(|| {
                    let (p, n) = edge_crossing(b.field, b.g, a, c);
                    (p, n.unwrap_or_else(|| edge_normal(e)), e)
                })
            })
            .collect()
    }

    fn bits(xs: &[(DVec2, DVec2, usize)]) -> Vec<[u64; 5]> {
        xs.iter()
            .map(|(p, n, e)| {
                [
                    p.x.to_bits(),
                    p.y.to_bits(),
                    n.x.to_bits(),
                    n.y.to_bits(),
                    *e as u64,
                ]
            })
            .collect()
    }

    proptest! {
        /// The table gives every cell the bits it worked out alone, also
        /// where grid signs were flipped against the field (the saddles and
        /// the main region do that), so that an edge's two ends agree in
        /// the field.
        #[test]
        fn the_edge_table_gives_each_cell_its_own_crossings(
            (w, h, levels) in (6usize..30, 6usize..30).prop_flat_map(|(w, h)| {
                (Just(w), Just(h), proptest::collection::vec(prop_oneof![Just(0u8), Just(255u8), any::<u8>()], w * h))
            }),
            cell in 2.0f64..5.0,
            flips in proptest::collection::vec(any::<prop::sample::Index>(), 0..6),
        ) {
            let values = levels.iter().map(|&l| l as f32 - 128.0).collect();
            let field = Field::from_values(w, h, values, 1.0);
            let mut g = GridSigns::new(&field, cell);
            for f in &flips {
                let k = f.index(g.fluid.len());
                g.fluid[k] = !g.fluid[k];
            }
            let opts = ContourOptions::default();
            let b = Builder { field: &field, g: &g, h: cell, opts: &opts, edges: EdgeCrossings::new(&field, &g) };
            let mut crossed = 0;
            for j in 0..g.ny {
                for i in 0..g.nx {
                    let (table, alone) = (b.crossings(i, j), crossings_alone(&b, i, j));
                    crossed += alone.len();
                    prop_assert_eq!(bits(&table), bits(&alone), "cell ({}, {})", i, j);
                }
            }
            prop_assume!(crossed > 0);
        }

        /// The mesh numbers its vertices and lists its quads as the direct
        /// definitions do: the cells with a producing corner, ascending, and
        /// a quad per producing grid point, row by row. On 1 and 3 threads.
        #[test]
        fn the_rows_build_the_mesh_of_the_definitions(
            (w, h, levels) in (3usize..40, 3usize..40).prop_flat_map(|(w, h)| {
                (Just(w), Just(h), proptest::collection::vec(prop_oneof![Just(0u8), Just(255u8), any::<u8>()], w * h))
            }),
            cell in 1.0f64..5.0,
        ) {
            let values = levels.iter().map(|&l| l as f32 - 128.0).collect();
            let field = Field::from_values(w, h, values, 1.0);
            let g = GridSigns::new(&field, cell);
            let (nx, ny) = (g.nx, g.ny);
            let active: Vec<usize> = (0..nx * ny)
                .filter(|&k| {
                    let (i, j) = (k % nx, k / nx);
                    [(i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1)]
                        .iter()
                        .any(|&(a, b)| produces(&g, &field, a, b))
                })
                .collect();
            let rank = |i: usize, j: usize| active.binary_search(&(j * nx + i)).map_or(u32::MAX, |n| n as u32);
            let mut quads = Vec::new();
            for j in 1..ny {
                for i in (1..nx).filter(|&i| produces(&g, &field, i, j)) {
                    quads.push([rank(i - 1, j - 1), rank(i, j - 1), rank(i, j), rank(i - 1, j)]);
                }
            }
            let opts = ContourOptions::default();
            for threads in [1, 3] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let mesh = pool.install(|| {
                    let b = Builder { field: &field, g: &g, h: cell, opts: &opts, edges: EdgeCrossings::new(&field, &g) };
                    b.build()
                });
                prop_assert_eq!(mesh.points.len(), active.len());
                prop_assert_eq!(&mesh.quads, &quads);
            }
        }

        /// Rows' items come out in row order, with each row's start.
        #[test]
        fn by_rows_lists_the_rows_in_order(counts in proptest::collection::vec(0usize..7, 0..40)) {
            let items = |j: usize| (0..counts[j]).map(move |k| (j * 10 + k) as u32);
            let (out, starts) = by_rows(counts.len(), items);
            let flat: Vec<u32> = (0..counts.len()).flat_map(items).collect();
            prop_assert_eq!(&out, &flat);
            prop_assert_eq!(starts.len(), counts.len() + 1);
            prop_assert_eq!(starts[0], 0);
            prop_assert_eq!(starts[counts.len()], out.len());
            for (j, n) in counts.iter().enumerate() {
                prop_assert_eq!(starts[j + 1] - starts[j], *n);
            }
        }
    }
}
