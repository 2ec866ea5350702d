//! Sparse linear algebra shared by the discretisations.
//!
//! * [`sparse`]: the CSR operator type every discretisation returns.
//! * [`krylov`]: Jacobi-preconditioned CG and BiCGSTAB (the FEM mass solves).
//! * [`reduce`]: parallel sums in a fixed order (the same bits on any thread count).

pub mod krylov;
pub mod reduce;
pub mod sparse;
