//! Checked arithmetic on sizes read from a blob: an overflow is an error, never a wrap or a
//! panic. Shared by the validation here and the runtime's arena layout.

/// A size computation overflowed `usize`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SizeOverflow;

pub fn add(a: usize, b: usize) -> Result<usize, SizeOverflow> {
    a.checked_add(b).ok_or(SizeOverflow)
}

pub fn mul(a: usize, b: usize) -> Result<usize, SizeOverflow> {
    a.checked_mul(b).ok_or(SizeOverflow)
}
