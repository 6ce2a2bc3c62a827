//! archmesh-writers: a neutral, face-based 2D mesh model and one module per
//! output format. Depends on no mesher code.
pub mod model;
pub use model::*;
