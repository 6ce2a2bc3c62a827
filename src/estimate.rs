//! The cell count of a run, estimated before anything is allocated, so a
//! run that would not fit in memory is refused up front with a number.
//!
//! Calibrated on the cases: the starting grid gives its fluid cells, the
//! clean-up layer one cell per wall crossing, and every refinement level k
//! adds about 13.5 · 3^(k−1) cells per wall crossing of the starting grid (the
//! templates split each wall quad in 9, the wall gets three times as many
//! quads per level, and the closure marks about as many again). Against
//! what is meshed: Reichstag (16 px cells) 2,386 / 4,492 / 10,810 / 29,764
//! for 0–3 levels against 2,214 / 4,319 / 10,829 / 30,359; occupant (8 px)
//! 9,951 against 9,855 at 2 levels; the 0.05 m scale run 2.38 million
//! against 2.38 million. With the ground refined too (its layers asked
//! for), the Reichstag at 1.6 and 0.4 m: 11,620 / 42,927 against
//! 11,569 / 42,302.

use crate::level::GridSigns;

/// Runs estimated above this many cells are refused unless raised
/// (about 7 GB at the measured 330 bytes per quad).
pub const DEFAULT_MAX_CELLS: u64 = 20_000_000;

/// Cells per wall crossing added by the first refinement level.
const FIRST_LEVEL_PER_CROSSING: f64 = 13.5;

/// Estimated quads of a run from the starting grid `g` refined `levels`
/// times, at the walls and at the frame sides in `frame_walls` (`Side`
/// bits; each of their fluid cells counts as a wall crossing without the
/// clean-up layer's cell).
pub fn estimate_cells(g: &GridSigns, levels: u32, frame_walls: u8) -> u64 {
    let (mut fluid, mut crossed) = (0u64, 0u64);
    for j in 0..g.ny {
        for i in 0..g.nx {
            let corners = [
                g.at(i, j),
                g.at(i + 1, j),
                g.at(i, j + 1),
                g.at(i + 1, j + 1),
            ];
            let n = corners.iter().filter(|&&f| f).count();
            if n > 0 {
                fluid += 1;
            }
            if n > 0 && n < 4 {
                crossed += 1;
            }
        }
    }
    let refined = FIRST_LEVEL_PER_CROSSING * (3f64.powi(levels as i32) - 1.0) / 2.0;
    let on_frame = frame_wall_cells(g, frame_walls) as f64;
    fluid + (crossed as f64 * (1.0 + refined) + on_frame * refined).round() as u64
}

/// The starting grid's fluid cells along the frame sides in `frame_walls`
/// (row 0 is the bottom).
fn frame_wall_cells(g: &GridSigns, frame_walls: u8) -> u64 {
    use crate::mesh::Side;
    let fluid_cell =
        |i: usize, j: usize| g.at(i, j) || g.at(i + 1, j) || g.at(i, j + 1) || g.at(i + 1, j + 1);
    let count = |cells: &mut dyn Iterator<Item = (usize, usize)>| {
        cells.filter(|&(i, j)| fluid_cell(i, j)).count() as u64
    };
    let on = |s: Side| frame_walls & s.bit() != 0;
    let (nx, ny) = (g.nx, g.ny);
    let mut n = 0;
    if on(Side::Bottom) {
        n += count(&mut (0..nx).map(|i| (i, 0)));
    }
    if on(Side::Top) {
        n += count(&mut (0..nx).map(|i| (i, ny - 1)));
    }
    if on(Side::Left) {
        n += count(&mut (0..ny).map(|j| (0, j)));
    }
    if on(Side::Right) {
        n += count(&mut (0..ny).map(|j| (nx - 1, j)));
    }
    n
}
