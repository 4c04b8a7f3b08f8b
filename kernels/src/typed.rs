//! Typed views of weight bytes. A version-5 blob stores every payload at a multiple of 64
//! bytes from its start, so a blob loaded at an aligned address hands the kernels bytes they
//! can read as `f32` or `u16` in place, without assembling each element from bytes. Where the
//! bytes are not aligned (an older blob, or a buffer at an odd address) or the target is big
//! endian, there is no view and the kernels decode bytes as before: same results either way.

/// `bytes` as little-endian f32 values, if they are aligned for f32 and the target is little
/// endian.
#[inline]
pub fn f32s(bytes: &[u8]) -> Option<&[f32]> {
    if cfg!(target_endian = "big") {
        return None;
    }
    // SAFETY: every bit pattern is a valid f32, and `align_to` puts only correctly aligned,
    // whole elements in the middle slice, which borrows `bytes` for as long as it does.
    let (head, mid, tail) = unsafe { bytes.align_to::<f32>() };
    (head.is_empty() && tail.is_empty()).then_some(mid)
}

/// `bytes` as little-endian u16 values (f16 bit patterns), under the same conditions.
#[inline]
pub fn u16s(bytes: &[u8]) -> Option<&[u16]> {
    if cfg!(target_endian = "big") {
        return None;
    }
    // SAFETY: as in `f32s`: every bit pattern is a valid u16, and `align_to` only yields
    // aligned whole elements.
    let (head, mid, tail) = unsafe { bytes.align_to::<u16>() };
    (head.is_empty() && tail.is_empty()).then_some(mid)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[repr(C, align(64))]
    struct Aligned([u8; 16]);

    #[test]
    fn aligned_bytes_read_as_their_values() {
        let mut a = Aligned([0; 16]);
        a.0[..4].copy_from_slice(&1.5f32.to_le_bytes());
        a.0[4..8].copy_from_slice(&(-2.0f32).to_le_bytes());
        assert_eq!(f32s(&a.0[..8]), Some(&[1.5f32, -2.0][..]));
        assert_eq!(u16s(&a.0[..4]).map(|v| v.len()), Some(2));
        assert_eq!(f32s(&a.0[..0]), Some(&[][..]));
    }

    #[test]
    fn misaligned_or_partial_bytes_have_no_view() {
        let a = Aligned([0; 16]);
        assert_eq!(f32s(&a.0[1..9]), None, "odd start");
        assert_eq!(f32s(&a.0[..7]), None, "partial element");
        assert_eq!(u16s(&a.0[1..5]), None);
    }
}
