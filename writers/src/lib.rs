//! archmesh-writers: a neutral, face-based 2D mesh model and one module per
//! output format. Depends on no mesher code.
//!
//! Flow: build a [`Mesh2d`], call [`Mesh2d::validate`] once to get a
//! [`FaceMesh`], then hand `&FaceMesh` to any writer:
//! [`fluent::write_fluent`], the [`foam`] file writers, [`vtk::write_vtu`],
//! [`vtk::write_boundary_vtu`], [`vtk::write_legacy_vtk`]. Validation can
//! also run in its two steps, [`Mesh2d::check`] then [`CellMesh::faces`]:
//! the writers that need no faces ([`vtk::write_vtu`],
//! [`vtk::write_legacy_vtk`], [`foam::write_points_as`]) take the
//! [`CellMesh`] of the first, so a caller may run them while it builds the
//! faces (archmesh builds the faces first: its VTU carries figures taken
//! on them, through [`vtk::write_vtu_with`]).
//!
//! Writers take any `impl Write` and buffer internally (64 KiB chunks), so an
//! unbuffered `File` is fine; a `BufWriter` is harmless. They never touch the
//! filesystem themselves (atomic temp-file-and-rename is the caller's job).
#![forbid(unsafe_code)]
pub mod error;
pub mod facemesh;
pub mod fluent;
pub mod foam;
pub mod foam_case;
pub mod model;
pub mod names;
mod numfmt;
mod validate;
pub mod vtk;

pub use error::ModelError;
pub use facemesh::{CellMesh, Face, FaceMesh};
pub use model::*;
