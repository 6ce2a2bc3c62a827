//! archmesh: all-quadrilateral CFD meshes from 2D architectural drawings.
//!
//! The pipeline, one module per stage (see ARCHITECTURE.md):
//! field → level → contour → untangle → refine → smooth → layers →
//! extend → quality, then patches and the writers.
#![forbid(unsafe_code)]
pub mod case;
pub mod contour;
pub mod error;
pub mod estimate;
pub mod extend;
pub mod field;
pub mod foam_setup;
pub mod headroom;
pub mod in_flight;
pub mod layers;
pub mod level;
pub mod mesh;
pub mod output;
pub mod paper_layers;
pub mod patch_colors;
pub mod patches;
pub mod pillow;
pub mod pipeline;
pub mod preview;
pub mod progress;
pub mod quality;
pub mod refine;
pub mod room;
pub mod run;
pub mod settings;
pub mod smooth;
pub mod solver_checks;
pub mod spike;
mod star;
mod star_table;
pub mod topology;
pub mod wall_spacing;
pub mod yplus;

pub use error::ArchmeshError;
