//! The neutral mesh model every writer reads. It knows nothing of how the
//! mesh was made: points, counter-clockwise quads, named patches on the
//! boundary edges, cell zones and per-cell fields.

/// Boundary condition family of a patch. Each writer maps it to its own
/// vocabulary (Fluent BC code, OpenFOAM patch type).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PatchKind {
    Wall,
    VelocityInlet,
    PressureInlet,
    PressureOutlet,
    Outflow,
    Symmetry,
    PressureFarField,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Patch {
    /// Name written to every format (Fluent zone name, OpenFOAM patch name).
    pub name: String,
    pub kind: PatchKind,
}

#[derive(Debug, Clone, PartialEq)]
pub struct CellZone {
    pub name: String,
}

/// One boundary edge. `nodes` run counter-clockwise around the one quad
/// that owns the edge (the domain lies to the left of `nodes[0] → nodes[1]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoundaryEdge {
    pub nodes: [u32; 2],
    /// Index into `Mesh2d::patches`.
    pub patch: u32,
}

/// A named per-cell scalar field (written as VTK cell data, Float32).
/// Single precision: these are figures to look at (seven digits), and the
/// model holds them through the writing, where ten of them at eight bytes
/// were 80 of the run's peak bytes per cell. Figures that must keep every
/// digit go to the VTK writers as `vtk::CellArray`s (Float64).
#[derive(Debug, Clone, PartialEq)]
pub struct CellField {
    pub name: String,
    pub values: Vec<f32>,
}

/// What the mesher hands over. Coordinates in metres.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh2d {
    pub points: Vec<[f64; 2]>,
    /// Quads, vertices counter-clockwise (positive area).
    pub cells: Vec<[u32; 4]>,
    /// Zone index of each cell (index into `zones`).
    pub cell_zone: Vec<u32>,
    pub zones: Vec<CellZone>,
    /// Every boundary edge exactly once, each with its patch.
    pub boundary: Vec<BoundaryEdge>,
    pub patches: Vec<Patch>,
    pub cell_fields: Vec<CellField>,
}
