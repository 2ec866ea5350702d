//! The geometry every discretisation stands on: neighbour search, the Delaunay
//! triangulation and its Voronoi dual. Nothing here knows about operators or particles'
//! physics.
//!
//! * [`kdtree`]: k-nearest and radius queries (const-generic dimension), `local_h`.
//! * [`delaunay`]: 2D Delaunay triangulation by Bowyer–Watson with exact predicates.
//! * [`voronoi`]: the Voronoi dual (cell areas, faces, volume derivatives), and cells
//!   closed at a free surface ([`voronoi::free_surface`]).
//! * [`frame`]: exact power-of-two rescaling, so that all of the above work at any scale.
//! * [`hull`]: the convex hull, collinear boundary points included.
//! * [`moving`]: the per-step geometry of a Voronoi simulation (flips, closed cells,
//!   derivatives, FEM weights).

pub mod delaunay;
pub mod frame;
pub mod hull;
pub mod kdtree;
pub mod moving;
pub mod voronoi;
