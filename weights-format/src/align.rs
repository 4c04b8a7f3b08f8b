//! Aligned tensor payloads (format version 5): every payload slice (f32 or f16 elements, int8
//! values, int8 scales) starts at a multiple of [`PAYLOAD_ALIGN`] bytes from the start of the
//! blob, so that a blob loaded at an aligned address gives kernels aligned, typed data.
//!
//! postcard stores a byte slice as its length and its bytes, so where a payload starts depends
//! on everything before it. Each payload is therefore stored with a fixed surplus of
//! `PAYLOAD_ALIGN` bytes: `[p] [p filler bytes] [data] [63 - p filler bytes]`. Because the
//! surplus is the same whatever `p` is, the writer encodes once with `p = 0`, finds where each
//! payload landed, and moves its data to the next aligned offset in place: no length and so
//! no other offset changes. The reader takes `p` from the first byte and checks the result
//! (and that the filler is zeros).

use crate::{Blob, Error, Result, Tensor, TensorData};

/// Alignment of every tensor payload in a version-5 blob, in bytes from the blob's start
/// (a cache line, and enough for any SIMD load).
pub const PAYLOAD_ALIGN: usize = 64;

/// The first format version whose payloads are aligned.
pub const ALIGNED_SINCE_VERSION: u16 = 5;

/// Calls `f` on every payload slice of `blob`, always in the same order.
fn for_each_payload<'a>(
    blob: &mut Blob<'a>,
    f: &mut dyn FnMut(&mut &'a [u8]) -> Result<()>,
) -> Result<()> {
    let mut tensor = |t: &mut Tensor<'a>| -> Result<()> {
        match &mut t.data {
            TensorData::F32(b) | TensorData::F16(b) => f(b),
            TensorData::I8 { scales, values } | TensorData::I8Rows4 { scales, values } => {
                f(scales)?;
                f(values)
            }
        }
    };
    let s = &mut blob.scalers;
    for t in [
        &mut s.pose_mean,
        &mut s.pose_std,
        &mut s.control_mean,
        &mut s.control_std,
        &mut s.silence,
    ] {
        tensor(t)?;
    }
    for step in blob.steps.iter_mut() {
        tensor(&mut step.inverse)?;
        tensor(&mut step.inverse_bias)?;
        for l in step.layers.iter_mut() {
            for t in [&mut l.w_ih, &mut l.w_hh, &mut l.b_ih, &mut l.b_hh] {
                tensor(t)?;
            }
        }
        tensor(&mut step.out_w)?;
        tensor(&mut step.out_b)?;
        if let Some(fw) = &mut step.forward {
            for t in [&mut fw.actnorm_bias, &mut fw.actnorm_logs, &mut fw.weight] {
                tensor(t)?;
            }
        }
    }
    if let Some(sk) = &mut blob.skeleton {
        tensor(&mut sk.constant_frame)?;
    }
    if let Some(start) = &mut blob.start_pose {
        tensor(start)?;
    }
    Ok(())
}

/// Replaces every stored (padded) payload of a just-decoded version-5 blob by its data, and
/// checks that each starts at a multiple of [`PAYLOAD_ALIGN`] from `base` (the blob's bytes).
pub(crate) fn strip_padding<'a>(blob: &mut Blob<'a>, base: &'a [u8]) -> Result<()> {
    let start = base.as_ptr() as usize;
    for_each_payload(blob, &mut |slice| {
        let stored: &'a [u8] = slice;
        let len = stored
            .len()
            .checked_sub(PAYLOAD_ALIGN)
            .ok_or(Error::BadPayload("shorter than its alignment surplus"))?;
        let p = *stored.first().ok_or(Error::BadPayload("empty"))? as usize;
        if p >= PAYLOAD_ALIGN {
            return Err(Error::BadPayload("padding byte out of range"));
        }
        let data = stored
            .get(1 + p..1 + p + len)
            .ok_or(Error::BadPayload("padding byte out of range"))?;
        if !(data.as_ptr() as usize)
            .wrapping_sub(start)
            .is_multiple_of(PAYLOAD_ALIGN)
        {
            return Err(Error::BadPayload("not aligned to 64 bytes"));
        }
        // The filler is zeros, so that one model has one encoding.
        let filler = stored
            .get(1..1 + p)
            .into_iter()
            .chain(stored.get(1 + p + len..));
        if filler.flatten().any(|&b| b != 0) {
            return Err(Error::BadPayload("non-zero filler"));
        }
        *slice = data;
        Ok(())
    })
}

#[cfg(feature = "alloc")]
mod write {
    use super::*;
    use alloc::vec;
    use alloc::vec::Vec;

    /// Every payload of `blob` as stored with `p = 0`: `[0] [data] [63 zero bytes]`.
    pub(crate) fn padded_payloads(blob: &Blob<'_>) -> Result<Vec<Vec<u8>>> {
        let mut copy = blob.clone();
        let mut out = Vec::new();
        for_each_payload(&mut copy, &mut |s| {
            let mut v = vec![0u8; s.len() + PAYLOAD_ALIGN];
            v[1..1 + s.len()].copy_from_slice(s);
            out.push(v);
            Ok(())
        })?;
        Ok(out)
    }

    /// `blob` with its payloads replaced, in order, by `payloads`.
    pub(crate) fn with_payloads<'b>(blob: &Blob<'b>, payloads: &'b [Vec<u8>]) -> Result<Blob<'b>> {
        let mut copy = blob.clone();
        let mut next = payloads.iter();
        for_each_payload(&mut copy, &mut |s| {
            *s = next.next().ok_or(Error::Encode)?;
            Ok(())
        })?;
        Ok(copy)
    }

    /// Moves each `p = 0` payload of the encoded `body` to its aligned place. `decode` gives
    /// the blob as encoded, with its payload slices borrowed from `body`.
    pub(crate) fn align_in_place(
        body: &mut [u8],
        decode: impl for<'b> FnOnce(&'b [u8]) -> Result<Blob<'b>>,
    ) -> Result<()> {
        let base = body.as_ptr() as usize;
        let mut places = Vec::new();
        let mut decoded = decode(body)?;
        for_each_payload(&mut decoded, &mut |s| {
            places.push((s.as_ptr() as usize - base, s.len()));
            Ok(())
        })?;
        // The decoded blob borrows `body`; it must be gone before the data move.
        drop(decoded);
        for (offset, stored_len) in places {
            let len = stored_len - PAYLOAD_ALIGN;
            let p = (PAYLOAD_ALIGN - (offset + 1) % PAYLOAD_ALIGN) % PAYLOAD_ALIGN;
            let stored = &mut body[offset..offset + stored_len];
            stored.copy_within(1..1 + len, 1 + p);
            stored[0] = p as u8;
            stored[1..1 + p].fill(0);
            stored[1 + p + len..].fill(0);
        }
        Ok(())
    }
}
#[cfg(feature = "alloc")]
pub(crate) use write::{align_in_place, padded_payloads, with_payloads};
