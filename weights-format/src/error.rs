use core::fmt;

/// Everything that can be wrong with a weight blob.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Error {
    /// Shorter than magic, version and checksum together.
    TooShort,
    /// The first bytes are not the stylegestures magic.
    BadMagic,
    /// A format version this build does not read.
    UnsupportedVersion(u16),
    /// The CRC-32 at the end does not match the contents.
    ChecksumMismatch,
    /// postcard could not decode the contents.
    Decode,
    /// Bytes left over between the decoded blob and the checksum.
    TrailingBytes,
    /// postcard could not encode the blob.
    Encode,
    /// A model dimension is zero, too large, or inconsistent with another.
    BadDimensions(&'static str),
    /// A size computed from the dimensions overflows.
    SizeOverflow,
    /// A tensor's shape or byte length does not match what the dimensions require.
    BadTensor(&'static str),
    /// The feature description (mel parameters, names) is inconsistent.
    BadFeatures(&'static str),
    /// The skeleton section is inconsistent.
    BadSkeleton(&'static str),
    /// The synthesis defaults (version 2) are out of range.
    BadSynthesisDefaults(&'static str),
    /// The style channel does not fit the control or its quantiles are not usable.
    BadStyle(&'static str),
    /// The root motion section (version 4) does not fit the pose or the skeleton.
    BadRoot(&'static str),
    /// A stored tensor payload's alignment padding (version 5) is damaged.
    BadPayload(&'static str),
}

impl From<crate::size::SizeOverflow> for Error {
    fn from(_: crate::size::SizeOverflow) -> Self {
        Error::SizeOverflow
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::TooShort => f.write_str("weight blob is truncated (too short)"),
            Error::BadMagic => f.write_str("not a stylegestures weight blob (bad magic)"),
            Error::UnsupportedVersion(v) => write!(
                f,
                "unsupported weight format version {v} (this build reads versions {} to {})",
                crate::OLDEST_FORMAT_VERSION,
                crate::FORMAT_VERSION
            ),
            Error::ChecksumMismatch => {
                f.write_str("weight blob is damaged or truncated (CRC-32 mismatch)")
            }
            Error::Decode => f.write_str(
                "weight blob could not be decoded (a damaged layout or a header value out of range)",
            ),
            Error::TrailingBytes => f.write_str("weight blob has trailing bytes"),
            Error::Encode => f.write_str("weight blob could not be encoded"),
            Error::BadDimensions(what) => write!(f, "bad model dimensions: {what}"),
            Error::SizeOverflow => {
                f.write_str("a size computed from the model dimensions overflows")
            }
            Error::BadTensor(what) => write!(f, "bad tensor: {what}"),
            Error::BadFeatures(what) => write!(f, "bad feature description: {what}"),
            Error::BadSkeleton(what) => write!(f, "bad skeleton: {what}"),
            Error::BadSynthesisDefaults(what) => write!(f, "bad synthesis defaults: {what}"),
            Error::BadStyle(what) => write!(f, "bad style channel: {what}"),
            Error::BadRoot(what) => write!(f, "bad root motion: {what}"),
            Error::BadPayload(what) => write!(f, "bad tensor payload: {what}"),
        }
    }
}

#[cfg(feature = "std")]
extern crate std;
#[cfg(feature = "std")]
impl std::error::Error for Error {}

/// Result with this crate's [`Error`].
pub type Result<T> = core::result::Result<T, Error>;
