//! # partdiff core
//!
//! Differential operators on scattered particles, the geometry they stand on, and the
//! particle set they share:
//!
//! * [`geometry`]: kd-tree, Bowyer–Watson Delaunay triangulation, Voronoi dual.
//! * [`linalg`]: the CSR operator type and the Krylov solvers.
//! * [`particles`]: the particle set every operator and the simulation share, and its
//!   spatial relabelling.
//! * [`kernels`]: SPH smoothing kernels.
//! * [`sim`]: particle hydrodynamics (SPH scheme, walls, time stepping, monitors).
//! * [`operators`]: the discretisations — [`operators::fem`], [`operators::voronoi`],
//!   [`operators::sph`], [`operators::maxent`].
//!
//! The Python bindings live in `py` (feature `python`) and nowhere else; [`alloc`] is the
//! global allocator (large blocks on transparent huge pages, Linux).

pub mod alloc;
pub mod error;
pub mod geometry;
pub mod kernels;
pub mod linalg;
pub mod operators;
pub mod particles;
pub mod sim;

#[cfg(feature = "python")]
mod py;

pub use error::{Error, Result};

/// Large blocks on transparent huge pages ([`alloc`]); the system allocator elsewhere.
#[cfg(target_os = "linux")]
#[global_allocator]
static GLOBAL: alloc::HugePageAlloc = alloc::HugePageAlloc;
