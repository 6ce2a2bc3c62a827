//! Boundary patches: every boundary edge gets exactly one named patch with
//! a type. Frame sides become inlet / outlet / ground / top by default;
//! wall edges (the solids' contours) become one `wall` patch, or one patch
//! per connected run of wall edges (per object) when asked; wall edges next
//! to a colour-coded patch's pixels take that patch (`patch_colors`).

use crate::mesh::{QuadMesh, Side};
use crate::pillow::is_wall_edge;
use archmesh_writers::PatchKind;

/// A patch's name and type.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatchSpec {
    pub name: String,
    #[serde(rename = "type")]
    pub kind: PatchKind,
}

impl PatchSpec {
    fn new(name: &str, kind: PatchKind) -> Self {
        PatchSpec {
            name: name.into(),
            kind,
        }
    }
}

/// Options of the patch assignment.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PatchOptions {
    /// Left frame side. Default `inlet`, velocity-inlet.
    pub left: PatchSpec,
    /// Right frame side. Default `outlet`, pressure-outlet.
    pub right: PatchSpec,
    /// Bottom frame side. Default `ground`, wall.
    pub bottom: PatchSpec,
    /// Top frame side. Default `top`, symmetry.
    pub top: PatchSpec,
    /// The solids' contours. Default `wall`, wall.
    pub wall: PatchSpec,
    /// One patch per connected run of wall edges, named `<wall>_1`, `<wall>_2`, …
    /// ordered by the leftmost point of each run. Default false.
    pub walls_per_object: bool,
    /// Colour-coded wall patches, in the order their ids are made. Default none.
    pub by_color: Vec<crate::patch_colors::ColorPatch>,
}

impl Default for PatchOptions {
    fn default() -> Self {
        PatchOptions {
            left: PatchSpec::new("inlet", PatchKind::VelocityInlet),
            right: PatchSpec::new("outlet", PatchKind::PressureOutlet),
            bottom: PatchSpec::new("ground", PatchKind::Wall),
            top: PatchSpec::new("top", PatchKind::Symmetry),
            wall: PatchSpec::new("wall", PatchKind::Wall),
            walls_per_object: false,
            by_color: Vec::new(),
        }
    }
}

impl PatchOptions {
    /// Frame sides whose patch is a wall (the ground): never extended.
    pub fn wall_sides(&self) -> Vec<Side> {
        [
            (Side::Left, &self.left),
            (Side::Right, &self.right),
            (Side::Bottom, &self.bottom),
            (Side::Top, &self.top),
        ]
        .into_iter()
        .filter(|(_, p)| p.kind == PatchKind::Wall)
        .map(|(s, _)| s)
        .collect()
    }
}

/// The patch of each boundary edge.
pub struct Assignment {
    pub patches: Vec<PatchSpec>,
    /// Boundary edges (nodes counter-clockwise around the owning quad).
    pub edges: Vec<[u32; 2]>,
    /// Patch index per edge.
    pub patch_of: Vec<u32>,
    /// Colour patches (indices into `by_color`) that no wall face took.
    pub unused_colors: Vec<usize>,
}

/// Which frame side an edge lies on, if any.
pub fn frame_side(mesh: &QuadMesh, a: u32, b: u32) -> Option<Side> {
    let shared = mesh.tags[a as usize].frame & mesh.tags[b as usize].frame;
    Side::ALL.into_iter().find(|s| shared & s.bit() != 0)
}

/// Assigns patches; frame patches with no edge are left out. `colors`
/// labels the drawing's pixels for `opts.by_color`.
pub fn assign(
    mesh: &QuadMesh,
    opts: &PatchOptions,
    colors: Option<&crate::patch_colors::ColorLabels>,
) -> Assignment {
    assign_with(mesh, mesh.boundary_edges(), opts, colors)
}

/// [`assign`] with the mesh's boundary edges at hand, in quad order (as
/// [`QuadMesh::boundary_edges`] gives them).
pub fn assign_with(
    mesh: &QuadMesh,
    boundary: Vec<crate::mesh::BoundaryEdge>,
    opts: &PatchOptions,
    colors: Option<&crate::patch_colors::ColorLabels>,
) -> Assignment {
    let edges: Vec<[u32; 2]> = boundary.iter().map(|e| e.nodes).collect();
    let wall_run = if opts.walls_per_object {
        wall_runs(mesh, &edges)
    } else {
        vec![0; edges.len()]
    };
    let mut patches: Vec<PatchSpec> = Vec::new();
    let index_of = |spec: PatchSpec, patches: &mut Vec<PatchSpec>| -> u32 {
        match patches.iter().position(|p| p.name == spec.name) {
            Some(i) => i as u32,
            None => {
                patches.push(spec);
                (patches.len() - 1) as u32
            }
        }
    };
    // Fixed order so that ids do not depend on which edge comes first.
    let order = [
        Some(Side::Left),
        Some(Side::Right),
        Some(Side::Bottom),
        Some(Side::Top),
        None,
    ];
    let sides: Vec<Option<Side>> = edges
        .iter()
        .map(|e| {
            if is_wall_edge(&mesh.tags, e[0], e[1]) {
                None
            } else {
                frame_side(mesh, e[0], e[1])
            }
        })
        .collect();
    let pos = |v: u32| mesh.points[v as usize];
    let color_of: Vec<Option<usize>> = edges
        .iter()
        .zip(&sides)
        .map(|(e, side)| match (side, colors) {
            (None, Some(c)) => c.of_face(pos(e[0]), pos(e[1])),
            _ => None,
        })
        .collect();
    let fixed_spec = |side: Option<Side>| match side {
        Some(Side::Left) => opts.left.clone(),
        Some(Side::Right) => opts.right.clone(),
        Some(Side::Bottom) => opts.bottom.clone(),
        Some(Side::Top) => opts.top.clone(),
        None => opts.wall.clone(),
    };
    let mut patch_of = vec![u32::MAX; edges.len()];
    for want in order {
        // Patch ids are made on first use, in edge order, once per patch.
        let mut fixed: Option<u32> = None;
        let mut per_run: Vec<u32> = Vec::new();
        for k in (0..edges.len()).filter(|&k| sides[k] == want && color_of[k].is_none()) {
            patch_of[k] = if want.is_none() && opts.walls_per_object {
                let run = wall_run[k] as usize;
                if per_run.len() <= run {
                    per_run.resize(run + 1, u32::MAX);
                }
                if per_run[run] == u32::MAX {
                    let spec = PatchSpec {
                        name: format!("{}_{}", opts.wall.name, run + 1),
                        kind: opts.wall.kind,
                    };
                    per_run[run] = index_of(spec, &mut patches);
                }
                per_run[run]
            } else {
                *fixed.get_or_insert_with(|| index_of(fixed_spec(want), &mut patches))
            };
        }
    }
    // Colour patches last, in their listed order.
    let mut unused_colors = Vec::new();
    for (i, c) in opts.by_color.iter().enumerate() {
        let mut id: Option<u32> = None;
        for k in (0..edges.len()).filter(|&k| color_of[k] == Some(i)) {
            patch_of[k] = *id.get_or_insert_with(|| index_of(c.patch.clone(), &mut patches));
        }
        if id.is_none() {
            unused_colors.push(i);
        }
    }
    Assignment {
        patches,
        edges,
        patch_of,
        unused_colors,
    }
}

/// Numbers the connected runs of wall edges 0, 1, … by their leftmost point.
fn wall_runs(mesh: &QuadMesh, edges: &[[u32; 2]]) -> Vec<u32> {
    let n = mesh.points.len();
    let mut edge_from = vec![u32::MAX; n];
    let mut edge_to = vec![u32::MAX; n];
    for (k, e) in edges.iter().enumerate() {
        edge_from[e[0] as usize] = k as u32;
        edge_to[e[1] as usize] = k as u32;
    }
    let is_wall = |k: usize| is_wall_edge(&mesh.tags, edges[k][0], edges[k][1]);
    let mut run = vec![u32::MAX; edges.len()];
    let mut runs: Vec<(f64, f64, Vec<usize>)> = Vec::new();
    for start in 0..edges.len() {
        if !is_wall(start) || run[start] != u32::MAX {
            continue;
        }
        // Walk back to the start of the run (or once round a closed loop).
        let mut first = start;
        for _ in 0..edges.len() {
            let p = edge_to[edges[first][0] as usize];
            if p == u32::MAX || !is_wall(p as usize) || p as usize == start {
                break;
            }
            first = p as usize;
        }
        let mut members = Vec::new();
        let mut k = first;
        loop {
            members.push(k);
            run[k] = runs.len() as u32;
            let next = edge_from[edges[k][1] as usize];
            if next == u32::MAX || !is_wall(next as usize) || run[next as usize] != u32::MAX {
                break;
            }
            k = next as usize;
        }
        let leftmost = members
            .iter()
            .map(|&k| mesh.points[edges[k][0] as usize])
            .fold((f64::MAX, f64::MAX), |m, p| {
                if (p.x, p.y) < m {
                    (p.x, p.y)
                } else {
                    m
                }
            });
        runs.push((leftmost.0, leftmost.1, members));
    }
    let mut order: Vec<usize> = (0..runs.len()).collect();
    order.sort_by(|&a, &b| {
        runs[a]
            .0
            .total_cmp(&runs[b].0)
            .then(runs[a].1.total_cmp(&runs[b].1))
    });
    let mut rank = vec![0u32; runs.len()];
    for (r, &i) in order.iter().enumerate() {
        rank[i] = r as u32;
    }
    run.iter()
        .map(|&r| if r == u32::MAX { 0 } else { rank[r as usize] })
        .collect()
}
