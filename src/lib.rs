//! archmesh: all-quadrilateral CFD meshes from 2D architectural drawings.
//!
//! The pipeline, one module per stage (see ARCHITECTURE.md):
//! field → level → contour → refine → smooth → quality.
pub mod mesh;
pub mod preview;
pub mod quality;
pub mod yplus;
