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
//! against 2.38 million.

use crate::level::GridSigns;

/// Runs estimated above this many cells are refused unless raised
/// (about 7 GB at the measured 330 bytes per quad).
pub const DEFAULT_MAX_CELLS: u64 = 20_000_000;

/// Cells per wall crossing added by the first refinement level.
const FIRST_LEVEL_PER_CROSSING: f64 = 13.5;

/// Estimated quads of a run from the starting grid `g` refined `levels`
/// times.
pub fn estimate_cells(g: &GridSigns, levels: u32) -> u64 {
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
    let per_crossing = 1.0 + FIRST_LEVEL_PER_CROSSING * (3f64.powi(levels as i32) - 1.0) / 2.0;
    fluid + (crossed as f64 * per_crossing).round() as u64
}
