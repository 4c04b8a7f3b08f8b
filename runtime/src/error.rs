use core::fmt;

/// Everything the runtime can refuse.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Error {
    /// The weight blob is malformed.
    Weights(stylegestures_weights::Error),
    /// The arena given to the synthesizer is smaller than `Model::arena_len()`.
    ArenaTooSmall { needed: usize, got: usize },
    /// A frame or latent slice has the wrong length.
    WrongLength { expected: usize, got: usize },
    /// A configuration value (temperature, mel parameters) is out of range.
    BadConfig(&'static str),
    /// Input values are not finite (NaN or infinity).
    NonFinite,
    /// A size computation overflowed.
    SizeOverflow,
    /// The flow produced a pose that is not finite: the model's weights overflow f32 on this
    /// input. The synthesizer must be [`reset`](crate::Synthesizer::reset) before reuse.
    NonFiniteOutput,
}

impl From<stylegestures_weights::Error> for Error {
    fn from(e: stylegestures_weights::Error) -> Self {
        Error::Weights(e)
    }
}

impl From<stylegestures_weights::size::SizeOverflow> for Error {
    fn from(_: stylegestures_weights::size::SizeOverflow) -> Self {
        Error::SizeOverflow
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Weights(e) => write!(f, "{e}"),
            Error::ArenaTooSmall { needed, got } => {
                write!(f, "arena too small: need {needed} f32 values, got {got}")
            }
            Error::WrongLength { expected, got } => {
                write!(f, "wrong length: expected {expected} values, got {got}")
            }
            Error::BadConfig(what) => write!(f, "bad configuration: {what}"),
            Error::NonFinite => f.write_str("input contains NaN or infinity"),
            Error::SizeOverflow => f.write_str("size computation overflowed"),
            Error::NonFiniteOutput => f.write_str(
                "the model produced a pose that is not finite (its weights overflow on this input)",
            ),
        }
    }
}

#[cfg(feature = "std")]
extern crate std;
#[cfg(feature = "std")]
impl std::error::Error for Error {}

/// Result with the runtime's [`Error`].
pub type Result<T> = core::result::Result<T, Error>;
