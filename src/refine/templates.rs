//! The refinement templates as data: the points each one adds, in the
//! order it adds them, and its quads over local ids (0..4 are the quad's
//! corners after rotation, 4.. the added points in order). Both the
//! counting and the filling passes of `refine_once` read the same tables,
//! so the two cannot disagree about how many points a quad adds or in
//! which order.

/// One point a template adds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Spec {
    /// On the edge from corner `.0` towards corner `.1`, one third along
    /// it: shared with the quad on the edge's other side.
    Edge(u8, u8),
    /// Inside, at bilinear coordinates (u, v) over the corners 0, 1, 2, 3.
    Inside(f64, f64),
}

/// A template: its added points and its quads.
#[derive(Debug)]
pub struct Template {
    pub specs: &'static [Spec],
    pub quads: &'static [[u8; 4]],
}

const T: f64 = 1.0 / 3.0;
/// 2/3, as `2.0 * T` (the same bits as `2.0 / 3.0`).
const TT: f64 = 2.0 * T;

/// The most points a template adds (the 3×3 grid's 12).
pub const MOST_SPECS: usize = 12;

/// Corner 0 marked: the corner square plus two quads.
pub static ONE: Template = Template {
    specs: &[Spec::Edge(0, 1), Spec::Edge(0, 3), Spec::Inside(T, T)],
    quads: &[[0, 4, 6, 5], [4, 1, 2, 6], [5, 6, 2, 3]],
};

/// Corners 0 and 1 marked: three small quads along edge 0–1, four above;
/// edge 2–3 unsplit.
pub static ADJACENT: Template = Template {
    specs: &[
        Spec::Edge(0, 1),
        Spec::Edge(1, 0),
        Spec::Edge(1, 2),
        Spec::Edge(0, 3),
        Spec::Inside(T, T),
        Spec::Inside(TT, T),
        Spec::Inside(T, TT),
        Spec::Inside(TT, TT),
    ],
    quads: &[
        [0, 4, 8, 7],
        [4, 5, 9, 8],
        [5, 1, 6, 9],
        [7, 8, 10, 3],
        [8, 9, 11, 10],
        [9, 6, 2, 11],
        [10, 11, 2, 3],
    ],
};

/// Corners 0, 1, 2 marked, 3 not: the 3×3 grid where it exists (six
/// quads) and two quads closing the corner at 3. Edge 2–3 is split once
/// near 2 and edge 3–0 once near 0, as the neighbours expect; no closure,
/// so a staircase wall does not spread refinement across the domain.
pub static THREE: Template = Template {
    specs: &[
        Spec::Edge(0, 1),
        Spec::Edge(1, 0),
        Spec::Edge(1, 2),
        Spec::Edge(2, 1),
        Spec::Edge(2, 3),
        Spec::Edge(0, 3),
        Spec::Inside(T, T),
        Spec::Inside(TT, T),
        Spec::Inside(T, TT),
        Spec::Inside(TT, TT),
    ],
    quads: &[
        [0, 4, 10, 9],
        [4, 5, 11, 10],
        [5, 1, 6, 11],
        [10, 11, 13, 12],
        [11, 6, 7, 13],
        [13, 7, 2, 8],
        [9, 10, 12, 3],
        [12, 13, 8, 3],
    ],
};

/// All four corners marked: a 3×3 grid. Grid point (u, v), u along edge
/// 0–1 and v along edge 0–3, has local id `G[v][u]`.
pub static ALL: Template = Template {
    specs: &[
        Spec::Edge(0, 1),
        Spec::Edge(1, 0),
        Spec::Edge(1, 2),
        Spec::Edge(2, 1),
        Spec::Edge(2, 3),
        Spec::Edge(3, 2),
        Spec::Edge(3, 0),
        Spec::Edge(0, 3),
        Spec::Inside(T, T),
        Spec::Inside(T, TT),
        Spec::Inside(TT, T),
        Spec::Inside(TT, TT),
    ],
    quads: &grid_quads(),
};

/// `G[v][u]`: the local id of the 3×3 grid's point (u, v).
const G: [[u8; 4]; 4] = [[0, 4, 5, 1], [11, 12, 14, 6], [10, 13, 15, 7], [3, 9, 8, 2]];

/// The grid's nine quads, row by row from edge 0–1.
const fn grid_quads() -> [[u8; 4]; 9] {
    let mut quads = [[0u8; 4]; 9];
    let mut k = 0;
    while k < 9 {
        let (u, v) = (k % 3, k / 3);
        quads[k] = [G[v][u], G[v][u + 1], G[v + 1][u + 1], G[v + 1][u]];
        k += 1;
    }
    quads
}
