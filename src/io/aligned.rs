//! Model bytes at a 64-byte aligned address. A version-5 blob stores every tensor payload at
//! a multiple of 64 bytes from its start, so held here its payloads are aligned in memory
//! too, and the kernels read them as typed slices in place (a `Vec<u8>` promises no
//! alignment).

use aligned_vec::{AVec, ConstAlign};

/// The alignment of [`AlignedBytes`], that of the blob's payloads.
pub const ALIGN: usize = stylegestures_weights::PAYLOAD_ALIGN;

/// Bytes whose first one is at a multiple of [`ALIGN`]; derefs to `[u8]`.
pub type AlignedBytes = AVec<u8, ConstAlign<ALIGN>>;

/// A copy of `bytes` at an aligned address.
pub fn aligned(bytes: &[u8]) -> AlignedBytes {
    AVec::from_slice(ALIGN, bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copies_start_aligned() {
        for n in [0, 1, 63, 64, 1000] {
            let v: Vec<u8> = (0..n).map(|i| i as u8).collect();
            let a = aligned(&v[..]);
            assert_eq!(&a[..], &v[..]);
            assert_eq!(a.as_ptr() as usize % ALIGN, 0, "{n} bytes");
        }
    }
}
