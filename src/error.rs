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
    /// Max-ent nodes without shape functions (no minimiser, too few neighbours, no
    /// convergence). The message says how many, which, why and what to do.
    #[error("{message}")]
    Infeasible {
        /// The failed nodes (every one; the message shows the first 20).
        nodes: Vec<usize>,
        /// The status code of each failed node (`operators::maxent::Status`).
        status: Vec<u8>,
        /// The explanation.
        message: String,
    },
    /// The geometry at one point (its cell) cannot be computed; `template` is the
    /// message with `{}` where the point's index stands, so that a builder working on
    /// internal labels can report the caller's ([`Error::relabel_point`]).
    #[error("{}", .template.replacen("{}", &.index.to_string(), 1))]
    AtPoint {
        /// Index of the point.
        index: usize,
        /// The message, `{}` standing for the index.
        template: String,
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

impl Error {
    /// This error with the index of an [`Error::AtPoint`] translated by `user` (internal
    /// label → caller's); other variants unchanged.
    #[must_use]
    pub fn relabel_point(self, user: impl Fn(usize) -> usize) -> Self {
        match self {
            Error::AtPoint { index, template } => Error::AtPoint {
                index: user(index),
                template,
            },
            e => e,
        }
    }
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
