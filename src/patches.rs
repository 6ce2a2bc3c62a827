//! Boundary patches: every boundary edge gets exactly one named patch with
//! a type. Frame sides become inlet / outlet / ground / top by default;
//! wall edges (the solids' contours) become one `wall` patch, or one patch
//! per connected run of wall edges (per object) when asked; wall edges next
//! to a colour-coded patch's pixels take that patch (`patch_colors`).

use crate::error::ArchmeshError;
use crate::mesh::{QuadMesh, Side};
use crate::pillow::is_wall_edge;
use archmesh_writers::names::{is_valid_name, RESERVED_NAMES};
use archmesh_writers::PatchKind;

/// The name of the mesh's one cell zone. Fluent's zones and patches share
/// one namespace, so no patch may take it.
pub const FLUID_ZONE: &str = "fluid";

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

impl PatchOptions {
    /// Checks every patch name before any meshing, so that a bad one is
    /// refused at once with the case key that sets it (the writers' model
    /// checks again, but only after the whole mesh is made, and cannot name
    /// the key). Two entries may share a name (their faces make one patch)
    /// only with the same type: otherwise one side would silently take the
    /// other's type, e.g. a symmetry top turned into a wall.
    pub fn check_names(&self) -> Result<(), ArchmeshError> {
        if self.walls_per_object {
            // Not in `named` (no patch takes it), but it starts every
            // per-object name, which must be valid.
            check_identifier("patches.wall", &self.wall.name)?;
        }
        let named = self.named();
        for (k, (key, spec)) in named.iter().enumerate() {
            check_name(key, &spec.name)?;
            let clash = named[..k]
                .iter()
                .find(|(_, s)| s.name == spec.name && s.kind != spec.kind);
            if let Some((first, s)) = clash {
                return Err(ArchmeshError::Option {
                    key: format!("{key}.name"),
                    why: format!(
                        "{:?} is also {first}'s name, whose type is {}, not {}; give the two patches different names or the same type",
                        spec.name,
                        kind_word(s.kind),
                        kind_word(spec.kind)
                    ),
                });
            }
            if self.walls_per_object && is_per_object_name(&spec.name, &self.wall.name) {
                return Err(ArchmeshError::Option {
                    key: format!("{key}.name"),
                    why: format!(
                        "{:?} is the name of one of the per-object wall patches ({w}_1, {w}_2, …); choose another",
                        spec.name,
                        w = self.wall.name
                    ),
                });
            }
        }
        Ok(())
    }

    /// The named patches with their case keys, in the order patch ids are
    /// made. With `walls_per_object` the wall's own name names no patch
    /// (its runs are `<wall>_1`, …), so it is left out.
    fn named(&self) -> Vec<(String, &PatchSpec)> {
        let mut named: Vec<(String, &PatchSpec)> = vec![
            ("patches.left".into(), &self.left),
            ("patches.right".into(), &self.right),
            ("patches.bottom".into(), &self.bottom),
            ("patches.top".into(), &self.top),
        ];
        if !self.walls_per_object {
            named.push(("patches.wall".into(), &self.wall));
        }
        named.extend(
            self.by_color
                .iter()
                .enumerate()
                .map(|(k, c)| (format!("patches.by_color[{k}]"), &c.patch)),
        );
        named
    }
}

/// A name the writers will take: an identifier, none of theirs.
fn check_name(key: &str, name: &str) -> Result<(), ArchmeshError> {
    check_identifier(key, name)?;
    if RESERVED_NAMES.contains(&name) || name == FLUID_ZONE {
        return Err(ArchmeshError::Option {
            key: format!("{key}.name"),
            why: format!("{name:?} is a name the writers use themselves; choose another"),
        });
    }
    Ok(())
}

/// A name every format's reader takes as one word.
fn check_identifier(key: &str, name: &str) -> Result<(), ArchmeshError> {
    if is_valid_name(name) {
        return Ok(());
    }
    Err(ArchmeshError::Option {
        key: format!("{key}.name"),
        why: format!("{name:?} is not a valid patch name; use an ASCII letter or '_' first, then letters, digits, '_', '-' or '.'"),
    })
}

/// A patch type as the case file spells it (its serde name).
fn kind_word(kind: PatchKind) -> String {
    match serde_json::to_value(kind) {
        Ok(serde_json::Value::String(w)) => w,
        _ => format!("{kind:?}"),
    }
}

/// True for `<wall>_<n>`, n = 1, 2, … without leading zeros: the names
/// `walls_per_object` makes.
fn is_per_object_name(name: &str, wall: &str) -> bool {
    name.strip_prefix(wall)
        .and_then(|rest| rest.strip_prefix('_'))
        .is_some_and(|n| {
            n.bytes().next().is_some_and(|b| (b'1'..=b'9').contains(&b))
                && n.bytes().all(|b| b.is_ascii_digit())
        })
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

#[cfg(test)]
mod tests {
    use super::*;

    fn refusal(opts: &PatchOptions) -> String {
        opts.check_names().unwrap_err().to_string()
    }

    #[test]
    fn the_defaults_pass() {
        PatchOptions::default().check_names().unwrap();
    }

    #[test]
    fn a_shared_name_needs_a_shared_type() {
        let mut opts = PatchOptions {
            right: PatchSpec::new("inlet", PatchKind::PressureOutlet),
            ..PatchOptions::default()
        };
        let e = refusal(&opts);
        assert!(e.starts_with("option `patches.right.name`: \"inlet\" is also patches.left's name, whose type is velocity-inlet, not pressure-outlet"), "{e}");
        opts.right.kind = PatchKind::VelocityInlet;
        opts.check_names().unwrap();
    }

    #[test]
    fn a_colour_patch_clashing_with_the_wall_is_named() {
        let mut opts = PatchOptions::default();
        opts.by_color.push(crate::patch_colors::ColorPatch {
            color: [255, 0, 0],
            tolerance: 40.0,
            patch: PatchSpec::new("wall", PatchKind::VelocityInlet),
        });
        let e = refusal(&opts);
        assert!(e.contains("`patches.by_color[0].name`"), "{e}");
        assert!(e.contains("patches.wall's name"), "{e}");
    }

    #[test]
    fn names_the_writers_refuse_are_refused_first() {
        for bad in [
            "",
            "9lives",
            "a b",
            "x(y)",
            "zone",
            "frontAndBack",
            FLUID_ZONE,
        ] {
            let opts = PatchOptions {
                top: PatchSpec::new(bad, PatchKind::Symmetry),
                ..PatchOptions::default()
            };
            let e = refusal(&opts);
            assert!(e.starts_with("option `patches.top.name`"), "{bad:?}: {e}");
        }
    }

    #[test]
    fn per_object_wall_names_are_kept_free() {
        let mut opts = PatchOptions {
            walls_per_object: true,
            ..PatchOptions::default()
        };
        // The wall's own name names no patch then: a side may take it.
        opts.top = PatchSpec::new("wall", PatchKind::Symmetry);
        opts.check_names().unwrap();
        opts.top = PatchSpec::new("wall_12", PatchKind::Symmetry);
        assert!(refusal(&opts).contains("per-object wall patches (wall_1, wall_2"));
        opts.wall.name = "my wall".into();
        assert!(refusal(&opts).starts_with("option `patches.wall.name`"));
        // Only `fluid_1`, … are written, so the wall may be called `fluid`.
        opts.wall.name = FLUID_ZONE.into();
        opts.top = PatchSpec::new("top", PatchKind::Symmetry);
        opts.check_names().unwrap();
        opts.wall.name = "wall".into();
        opts.top = PatchSpec::new("wall_12", PatchKind::Symmetry);
        assert!(refusal(&opts).contains("per-object wall patches (wall_1, wall_2"));
        for free in ["wall_", "wall_1a", "walls_1", "wall_0", "wall_07"] {
            opts.top = PatchSpec::new(free, PatchKind::Symmetry);
            opts.check_names().unwrap();
        }
    }
}
