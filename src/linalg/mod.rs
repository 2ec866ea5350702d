//! Sparse linear algebra shared by the discretisations.
//!
//! * [`sparse`]: the CSR operator type every discretisation returns.
//! * [`krylov`]: Jacobi-preconditioned CG and BiCGSTAB (the FEM mass solves).

pub mod krylov;
pub mod sparse;
