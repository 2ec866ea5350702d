//! The one error type of the core. It knows nothing of Python: `src/py/errors.rs`
//! maps every variant to a Python exception in one place.

/// Everything that can go wrong in the core, with the index that failed where
/// there is one.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A shape, length or parameter is not acceptable.
    #[error("{0}")]
    InvalidInput(String),
    /// A coordinate or value is NaN or infinite.
    #[error("point {index} has a non-finite coordinate")]
    NonFinite {
        /// Index of the offending point.
        index: usize,
    },
    /// Fewer points than the construction needs.
    #[error("{what} needs at least {need} points, got {n}")]
    TooFewPoints {
        /// What was being built.
        what: &'static str,
        /// Points given.
        n: usize,
        /// Points needed.
        need: usize,
    },
    /// Every point lies on one line: no triangle exists.
    #[error("points: all {n} points are collinear; no triangle exists")]
    Collinear {
        /// Number of points.
        n: usize,
    },
    /// Two points coincide exactly.
    #[error(
        "points {first} and {second} are duplicates (identical coordinates); remove one of them"
    )]
    Duplicate {
        /// The earlier index.
        first: usize,
        /// The later index.
        second: usize,
    },
    /// A max-ent node whose dual problem has no minimiser.
    #[error("max-ent problem has no solution at {count} node(s) {nodes:?}: {reason}")]
    Infeasible {
        /// Indices of the failed evaluation nodes (at most the first 20 are kept in the message).
        nodes: Vec<usize>,
        /// Total number of failed nodes.
        count: usize,
        /// Why (first failure's reason).
        reason: String,
    },
    /// A max-ent Newton iteration did not reach its tolerance.
    #[error("max-ent Newton at node {node} stopped after {iterations} iterations (|grad| = {residual:.3e})")]
    NotConverged {
        /// Evaluation node.
        node: usize,
        /// Iterations done.
        iterations: usize,
        /// Final scaled gradient norm.
        residual: f64,
    },
    /// A sparse or dense factorisation failed.
    #[error("matrix is singular: {0}")]
    Singular(String),
    /// An output could not be allocated (reported instead of aborting the process).
    #[error("cannot allocate {bytes} bytes for the {what}")]
    OutOfMemory {
        /// What was being allocated.
        what: &'static str,
        /// Bytes requested.
        bytes: usize,
    },
}

/// `Result` with the crate's [`Error`].
pub type Result<T, E = Error> = core::result::Result<T, E>;

/// Check that every coordinate is finite; name the first bad point.
pub fn check_finite<const D: usize>(points: &[[f64; D]]) -> Result<()> {
    match points.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
        Some(index) => Err(Error::NonFinite { index }),
        None => Ok(()),
    }
}
