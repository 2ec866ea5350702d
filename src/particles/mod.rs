//! Particle sets: the points every operator and the simulation share, with what is
//! derived from them.
//!
//! * [`relabel`]: node labels along a space-filling curve and the translation back.

pub mod relabel;
