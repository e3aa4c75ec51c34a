//! The library's one error type.

use std::path::PathBuf;

/// Everything that can go wrong because of *data* (a spec file, a series file, a grid that
/// would not fit in memory, an unwritable directory).
///
/// Caller bugs (for example two histograms on different grids handed to a function that
/// documents that they must match) panic instead; such functions list it under `# Panics`.
/// Every message names the offending value, and where there is one, the file and the field.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A spec, series or histogram file could not be parsed (bad TOML/JSON, unknown or
    /// missing key, wrong type). The message carries the line where the parser knows it.
    #[error("{path}: {message}")]
    Parse {
        /// The file being read.
        path: PathBuf,
        /// What is wrong and where.
        message: String,
    },
    /// A field holds a value outside its domain (NaN, a negative length, `min > max`, ...).
    #[error("{context}: `{field}` {reason}")]
    InvalidValue {
        /// Where the field lives, e.g. `spec.toml: module "vgt"`.
        context: String,
        /// The field's name.
        field: String,
        /// Why the value is refused, naming the value.
        reason: String,
    },
    /// A truss state whose three leg lengths cannot be assembled.
    #[error(
        "{context}module \"{module}\": infeasible truss state: left = {left}, right = {right}, diagonal = {diagonal} \
         (width {width}): {reason}"
    )]
    InfeasibleTruss {
        /// Where the module is defined (e.g. `spec.toml: `), or empty.
        context: String,
        /// The module's name.
        module: String,
        /// Left leg length.
        left: f64,
        /// Right leg length.
        right: f64,
        /// Diagonal leg length.
        diagonal: f64,
        /// Base and top width.
        width: f64,
        /// Which circle intersection fails.
        reason: String,
    },
    /// A chain entry names a module that is not defined.
    #[error("{context}: chain entry {index} names unknown module \"{module}\" (defined: {defined})")]
    UnknownModule {
        /// The spec file.
        context: String,
        /// Index of the `[[chain]]` entry, from 1.
        index: usize,
        /// The unknown name.
        module: String,
        /// The names that are defined, comma separated.
        defined: String,
    },
    /// Allocating something would exceed a documented memory limit.
    #[error("{what} would need {needed_mib:.1} MiB, more than the limit of {limit_mib:.1} MiB{hint}")]
    TooMuchMemory {
        /// What was to be allocated (and its shape).
        what: String,
        /// The estimate, in MiB.
        needed_mib: f64,
        /// The limit, in MiB.
        limit_mib: f64,
        /// Advice, starting with "; " or empty.
        hint: String,
    },
    /// A grid whose bin indices or bin count do not fit the library's index arithmetic
    /// (coordinates beyond [`crate::grid::MAX_INDEX`] bins from the origin, or more than
    /// [`crate::grid::MAX_BINS`] bins).
    #[error("{context}: {reason}")]
    GridTooLarge {
        /// What the grid is for, or which coordinate overflowed.
        context: String,
        /// The offending values.
        reason: String,
    },
    /// A chain has too many configurations for exact enumeration.
    #[error(
        "{configurations} configurations exceed the enumeration limit of {limit:.3e}; \
         use `wsdensity sample` (Monte Carlo) or `wsdensity workspace --method discrete|hermite`, \
         or raise the limit with --max-configurations"
    )]
    TooManyConfigurations {
        /// The configuration count, formatted (it may not fit any integer type).
        configurations: String,
        /// The limit in force.
        limit: f64,
    },
    /// Two operands do not fit together (different spacing or angle counts, ...).
    #[error("incompatible inputs: {0}")]
    Mismatch(String),
    /// Reading or writing a file failed.
    #[error("{path}: {cause}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error (shown in the message, so not chained as a source).
        cause: std::io::Error,
    },
    /// An exact inverse-kinematics query would visit too many head configurations.
    #[error(
        "exact IK would query the exact tail ({tail}) once for every head configuration ({head}), more than \
         the limit of {limit:.3e}; use --solver beam (the default) or greedy, a longer --exact-tail, or raise \
         --max-exact-queries"
    )]
    ExactTooLarge {
        /// The head's size, formatted.
        head: String,
        /// The tail's size, formatted.
        tail: String,
        /// The limit in force.
        limit: f64,
    },
    /// A saved IK plan does not belong to this chain or this version.
    #[error("{path}: this IK plan cannot be used: {reason}; rebuild it with `wsdensity ik-plan`")]
    PlanMismatch {
        /// The plan directory.
        path: PathBuf,
        /// What differs.
        reason: String,
    },
    /// The computation was cancelled through its [`Progress`](crate::progress::Progress).
    #[error("cancelled")]
    Cancelled,
    /// Drawing a picture failed.
    #[error("{path}: cannot draw the picture: {message}")]
    Render {
        /// The picture's file.
        path: PathBuf,
        /// The plotting backend's message.
        message: String,
    },
}

/// The library's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// Shorthand for [`Error::InvalidValue`].
    pub fn invalid(context: impl Into<String>, field: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidValue { context: context.into(), field: field.into(), reason: reason.into() }
    }

    /// Shorthand for [`Error::Io`].
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), cause: source }
    }
}
