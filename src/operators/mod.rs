//! The discretisations: each builds gradient, divergence and Laplacian operators as
//! [`crate::linalg::sparse::Csr`] matrices over a particle cloud.
//!
//! * [`fem`]: P1 finite elements on the Delaunay triangulation (document §4.2, §5.3).
//! * [`voronoi`]: Voronoi-particle operators (Serrano & Español; document §5.1).
//! * [`sph`]: SPH operators (document §4.3.2, §5.3.3).
//! * [`maxent`]: LME and SME shape functions (document ch. 6, 7, Appendix A).

pub mod fem;
pub mod maxent;
pub mod sph;
pub mod voronoi;
