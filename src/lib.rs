//! # partdiff core
//!
//! Differential operators on scattered particles and the geometry they stand on:
//!
//! * [`kdtree`]: k-nearest and radius queries (const-generic dimension), `local_h`.
//! * [`delaunay`]: 2D Delaunay triangulation by Bowyer–Watson with exact predicates.
//! * [`voronoi`]: the Voronoi dual (cell areas, faces, volume derivatives).
//! * [`sparse`]: the CSR operator type every discretisation returns.
//! * [`reorder`]: spatial relabelling of nodes for cache locality.
//! * [`krylov`]: Jacobi-preconditioned CG and BiCGSTAB (the FEM mass solves).
//! * [`fem`], [`voronoi_ops`], [`sph`], [`maxent`]: the discretisations.
//!
//! The Python bindings live in `py` (feature `python`) and nowhere else.

pub mod delaunay;
pub mod error;
pub mod fem;
pub mod kdtree;
pub mod krylov;
pub mod maxent;
pub mod reorder;
pub mod sparse;
pub mod sph;
pub mod voronoi;
pub mod voronoi_ops;

#[cfg(feature = "python")]
mod py;

pub use error::{Error, Result};
