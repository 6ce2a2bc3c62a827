//! Why a [`Mesh2d`](crate::Mesh2d) was rejected by
//! [`Mesh2d::validate`](crate::Mesh2d::validate). Every variant carries the
//! ids (indices into the `Mesh2d` vectors, as the caller numbered them) of the
//! cells, edges and points involved, so the mesher can point at the culprit.

/// A defect in a [`Mesh2d`](crate::Mesh2d). Cell ids are indices into
/// `Mesh2d::cells`, edge ids into `Mesh2d::boundary`, point ids into
/// `Mesh2d::points`, patch ids into `Mesh2d::patches`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("mesh has no cells")]
    NoCells,
    #[error("too many {what}: {count} (the formats allow at most {max})")]
    TooLarge {
        what: &'static str,
        count: usize,
        max: usize,
    },
    #[error("point {point} has a non-finite coordinate")]
    NonFinitePoint { point: u32 },
    #[error("point {point} is used by no cell")]
    UnusedPoint { point: u32 },
    #[error("cell {cell} refers to point {point}, which does not exist")]
    CellPointOutOfRange { cell: u32, point: u32 },
    #[error("cell {cell} uses point {point} more than once")]
    RepeatedCellPoint { cell: u32, point: u32 },
    #[error("cell {cell} has area {area} m² (it must be counter-clockwise, area > 0)")]
    NonPositiveArea { cell: u32, area: f64 },
    #[error("edge {nodes:?} is used by cells {cells:?}; an edge may border at most two cells")]
    NonManifoldEdge { nodes: [u32; 2], cells: Vec<u32> },
    #[error("cells {cells:?} both run along edge {nodes:?} in the same direction (one is reversed or they overlap)")]
    InconsistentOrientation { nodes: [u32; 2], cells: [u32; 2] },
    #[error("edge {nodes:?} of cell {cell} borders no other cell and is missing from `boundary`")]
    MissingBoundaryEdge { cell: u32, nodes: [u32; 2] },
    #[error("boundary edges {edges:?} both describe edge {nodes:?}")]
    DuplicateBoundaryEdge { edges: [u32; 2], nodes: [u32; 2] },
    #[error("boundary edge {edge} {nodes:?} is not an edge of any cell")]
    StrayBoundaryEdge { edge: u32, nodes: [u32; 2] },
    #[error("boundary edge {edge} {nodes:?} lies between cells {cells:?}, so it is interior")]
    InteriorBoundaryEdge {
        edge: u32,
        nodes: [u32; 2],
        cells: [u32; 2],
    },
    #[error("boundary edge {edge} {nodes:?} runs clockwise around its cell {cell} (it must run counter-clockwise)")]
    ReversedBoundaryEdge {
        edge: u32,
        cell: u32,
        nodes: [u32; 2],
    },
    #[error("boundary edge {edge} refers to point {point}, which does not exist")]
    BoundaryPointOutOfRange { edge: u32, point: u32 },
    #[error("boundary edge {edge} refers to patch {patch}, which does not exist")]
    BadPatchIndex { edge: u32, patch: u32 },
    #[error("cell_zone has {found} entries for {expected} cells")]
    CellZoneLength { expected: usize, found: usize },
    #[error("cell {cell} is in zone {zone}, which does not exist")]
    BadZoneIndex { cell: u32, zone: u32 },
    #[error("cell field {field:?} has {found} values for {expected} cells")]
    FieldLength {
        field: String,
        expected: usize,
        found: usize,
    },
    #[error("{what} name {name:?} is not a valid identifier (ASCII letter or '_' first, then letters, digits, '_', '-', '.')")]
    InvalidName { what: &'static str, name: String },
    #[error("name {name:?} is used twice (patch and zone names share one namespace, field names another)")]
    DuplicateName { name: String },
    #[error("name {name:?} is reserved by a writer")]
    ReservedName { name: String },
}
