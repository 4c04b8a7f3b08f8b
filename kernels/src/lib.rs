//! Matrix-vector kernels for stylegestures' weight types, after tract-linalg's shape: a
//! portable definition ([`Kernels`]), a scalar reference variant ([`scalar`]), and
//! per-architecture variants (x86-64 AVX2 and AVX-512, aarch64 NEON with and without the
//! dot-product extension, the Cortex-M DSP extension).
//!
//! Every kernel computes `y = W x` (or `y += W x`) for a row-major `W` stored as little-endian
//! bytes, as the weight blob holds it:
//! - f32 and f16 weights multiply f32 activations;
//! - int8 weights (one f32 scale per row) multiply activations quantised to 13-bit integers
//!   per vector ([`quantize_activations`]), accumulated exactly in i32;
//! - int8 weights interleaved per four rows ([`rows4_index`], [`Kernels::matvec_i8_rows4`])
//!   multiply activations quantised to 8 bits ([`quantize_activations_8bit`]): one stream of
//!   64-byte lines for four rows, and on AVX-512 VNNI one byte dot product (`vpdpbusd`) per
//!   line.
//!
//! Every variant gives bit-identical int8 results; f32 and f16 results differ only by
//! summation order.
//!
//! Which variant runs: [`Kernels::best`]. With the `std` feature it detects CPU features at
//! run time (call it once, at load); without, it picks what `cfg(target_feature)` enables.
//! `unsafe` is confined to the SIMD variants and the typed views of [`typed`], each block with
//! its `// SAFETY:` argument.
//!
//! Weights aligned for their type (a version-5 blob loaded at an aligned address) are read
//! as typed slices ([`typed`]); others are decoded from bytes, with the same results.
//!
//! Also here: the exp-based activations of the SIMD cells ([`activation`]) and the real FFT of
//! the runtime's front end ([`fft`]). Depends on no other crate of the workspace (libm, and
//! std only for CPU detection); the runtime uses it. `kernels/tests/variants.rs` is the one
//! suite every variant passes.
#![no_std]
#![deny(unsafe_op_in_unsafe_fn)]

#[cfg(feature = "std")]
extern crate std;

#[cfg(target_arch = "aarch64")]
mod aarch64;
pub mod activation;
#[cfg(target_arch = "arm")]
mod arm;
pub mod fft;
pub mod scalar;
pub mod typed;
#[cfg(target_arch = "x86_64")]
mod x86_64;

/// Largest magnitude of a quantised activation (13 bits). With int8 weights a block of
/// [`INT_BLOCK`] products sums to at most 128 * 4095 * 4096 < 2^31, so i32 never overflows.
pub const ACTIVATION_MAX: i16 = 4095;
/// Columns accumulated in i32 before the partial sum is moved to f32.
pub const INT_BLOCK: usize = 4096;
/// Largest magnitude of a quantised activation for the four-row interleaved int8 layout
/// ([`Kernels::matvec_i8_rows4`]): 8 bits, so that a CPU with byte dot products (VNNI's
/// `vpdpbusd`) multiplies 64 weights by 64 activations in one instruction. The error per
/// element is at most `max|x| / 254`.
pub const ACTIVATION_MAX_8BIT: i16 = 127;
/// Columns of one piece of the interleaved int8 layout: each row of a group of four
/// contributes this many consecutive bytes (a cache line), then the next row's piece follows.
pub const ROWS4_PIECE: usize = 64;

/// Bytes of a `rows x cols` int8 matrix in the four-row interleaved layout: the rows padded to
/// a multiple of four and each row to a multiple of [`ROWS4_PIECE`] columns. Row `r`, column
/// `c` is at [`rows4_index`]. `None` on overflow.
pub fn rows4_len(rows: usize, cols: usize) -> Option<usize> {
    rows.div_ceil(4)
        .checked_mul(cols.div_ceil(ROWS4_PIECE))?
        .checked_mul(4 * ROWS4_PIECE)
}

/// Where row `r`, column `c` of a `cols`-column matrix lies in the four-row interleaved
/// layout: group `r / 4`, then piece `c / 64`, then row `r % 4`, then column `c % 64`. The
/// pieces of a group for columns `64 k .. 64 k + 64` are one run of 256 bytes.
pub fn rows4_index(cols: usize, r: usize, c: usize) -> usize {
    let pieces = cols.div_ceil(ROWS4_PIECE);
    ((r / 4 * pieces + c / ROWS4_PIECE) * 4 + r % 4) * ROWS4_PIECE + c % ROWS4_PIECE
}

/// A shape that does not fit the kernel's slices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShapeError {
    /// The weight bytes are not `rows * cols * element size` (rows = `y.len()`, cols =
    /// `x.len()`).
    Weights,
    /// Int8: not one 4-byte scale per row.
    Scales,
    /// Int8, four-row interleaved layout: the weight bytes are not [`rows4_len`].
    Layout,
    /// Int8: the activation scratch is shorter than `x`.
    Scratch,
    /// A recurrent cell's gates are not 4H (LSTM) or 3H (GRU) for a state of H.
    Gates,
}

impl core::fmt::Display for ShapeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ShapeError::Weights => "weight bytes do not match rows x cols",
            ShapeError::Scales => "int8 weights need one f32 scale per row",
            ShapeError::Layout => "interleaved int8 weight bytes do not match rows x cols",
            ShapeError::Scratch => "activation scratch is shorter than the input",
            ShapeError::Gates => "gate pre-activations do not match the cell state",
        })
    }
}

/// `y[r] (+)= sum_c W[r, c] x[c]`. The caller checked `w.len() == y.len() * x.len() * size`.
pub(crate) type FloatKernel = fn(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool);
/// `y[r] (+)= scale[r] * sum_c W[r, c] x[c]` with `x` quantised into `scratch`. The caller
/// checked the lengths (`values`: rows x cols, `scales`: 4 x rows, `scratch`: cols).
pub(crate) type IntKernel = fn(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    scratch: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
);
/// One LSTM cell update from its gate pre-activations (lengths checked by the caller).
pub(crate) type LstmKernel = fn(gates: &[f32], c: &mut [f32], h: &mut [f32]);
/// One GRU cell update (lengths checked by the caller).
pub(crate) type GruKernel = fn(gi: &[f32], gh: &[f32], h: &mut [f32]);
/// The wrapping sum of bytes as little-endian u64 words (see [`Kernels::sum_words`]).
pub(crate) type SumKernel = fn(bytes: &[u8]) -> u64;

/// One variant: a name, a matrix-vector kernel per weight type, and the recurrent cells.
#[derive(Clone, Copy)]
pub struct Kernels {
    name: &'static str,
    f32: FloatKernel,
    f16: FloatKernel,
    i8: IntKernel,
    i8_rows4: IntKernel,
    lstm: LstmKernel,
    gru: GruKernel,
    sum_words: SumKernel,
}

impl core::fmt::Debug for Kernels {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Kernels").field("name", &self.name).finish()
    }
}

impl PartialEq for Kernels {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
    }
}

impl Kernels {
    /// The portable reference.
    pub const SCALAR: Kernels = Kernels {
        name: "scalar",
        f32: scalar::matvec_f32,
        f16: scalar::matvec_f16,
        i8: scalar::matvec_i8,
        i8_rows4: scalar::matvec_i8_rows4,
        lstm: scalar::lstm_cell,
        gru: scalar::gru_cell,
        sum_words: scalar::sum_words,
    };

    /// The fastest variant this CPU runs: by run-time detection with `std`, else by the
    /// target features the build enables.
    pub fn best() -> Kernels {
        Self::available().last().unwrap_or(Self::SCALAR)
    }

    /// Every variant this CPU can run, slowest (the scalar reference) first.
    pub fn available() -> impl Iterator<Item = Kernels> {
        let mut out = [None; 5];
        out[0] = Some(Self::SCALAR);
        #[cfg(target_arch = "x86_64")]
        {
            out[1] = x86_64::avx2();
            out[2] = x86_64::avx512();
            out[3] = x86_64::avx512vnni();
        }
        #[cfg(target_arch = "aarch64")]
        {
            out[1] = aarch64::neon();
            out[2] = aarch64::neon_dotprod();
        }
        #[cfg(target_arch = "arm")]
        {
            out[1] = arm::dsp();
        }
        out.into_iter().flatten()
    }

    /// The available variant called `name` (`scalar`, `avx2`, `avx512`, `avx512vnni`, `neon`,
    /// `neon-dotprod`, `cortex-m-dsp`).
    pub fn by_name(name: &str) -> Option<Kernels> {
        Self::available().find(|k| k.name == name)
    }

    pub fn name(&self) -> &'static str {
        self.name
    }

    /// `y = W x` (or `y += W x`), `W` f32, `y.len()` rows by `x.len()` columns.
    pub fn matvec_f32(
        &self,
        w: &[u8],
        x: &[f32],
        y: &mut [f32],
        accumulate: bool,
    ) -> Result<(), ShapeError> {
        float_matvec(self.f32, 4, w, x, y, accumulate)
    }

    /// As [`matvec_f32`](Self::matvec_f32) with f16 weights.
    pub fn matvec_f16(
        &self,
        w: &[u8],
        x: &[f32],
        y: &mut [f32],
        accumulate: bool,
    ) -> Result<(), ShapeError> {
        float_matvec(self.f16, 2, w, x, y, accumulate)
    }

    /// As [`matvec_f32`](Self::matvec_f32) with int8 weights (`values`, and one f32 scale
    /// per row in `scales`); `x` is quantised into `scratch` first (see
    /// [`quantize_activations`]). A non-finite `x` gives NaN rows.
    pub fn matvec_i8(
        &self,
        values: &[u8],
        scales: &[u8],
        x: &[f32],
        scratch: &mut [i16],
        y: &mut [f32],
        accumulate: bool,
    ) -> Result<(), ShapeError> {
        check_weights(values, 1, x.len(), y.len())?;
        let xq = int8_scratch(scales, y.len(), scratch, x.len())?;
        (self.i8)(values, scales, x, xq, y, accumulate);
        Ok(())
    }

    /// As [`matvec_i8`](Self::matvec_i8) with the weights in the four-row interleaved layout
    /// ([`rows4_index`]; `values` is [`rows4_len`] bytes, the padding read as anything) and
    /// `x` quantised to 8 bits ([`ACTIVATION_MAX_8BIT`]). Every variant gives the same bits,
    /// and the same bits as row-major weights with 8-bit activations would.
    pub fn matvec_i8_rows4(
        &self,
        values: &[u8],
        scales: &[u8],
        x: &[f32],
        scratch: &mut [i16],
        y: &mut [f32],
        accumulate: bool,
    ) -> Result<(), ShapeError> {
        if Some(values.len()) != rows4_len(y.len(), x.len()) {
            return Err(ShapeError::Layout);
        }
        let xq = int8_scratch(scales, y.len(), scratch, x.len())?;
        (self.i8_rows4)(values, scales, x, xq, y, accumulate);
        Ok(())
    }
}

impl Kernels {
    /// The wrapping sum of `bytes` as little-endian 64-bit words, the last `len % 8` bytes
    /// added one by one: every byte read once, at the speed of the widest loads the variant
    /// has. Every variant gives the same value (wrapping addition does not depend on the
    /// order). For measuring how fast this machine reads a model's bytes: the floor under a
    /// frame, which reads every weight once.
    pub fn sum_words(&self, bytes: &[u8]) -> u64 {
        (self.sum_words)(bytes)
    }

    /// LSTM step from the gate pre-activations `gates` (i, f, g, o; 4H) for the state `c`,
    /// `h` (H each): `c' = s(f) c + s(i) tanh(g)`, `h' = s(o) tanh(c')`.
    pub fn lstm_cell(&self, gates: &[f32], c: &mut [f32], h: &mut [f32]) -> Result<(), ShapeError> {
        if c.len() != h.len() || Some(gates.len()) != h.len().checked_mul(4) {
            return Err(ShapeError::Gates);
        }
        (self.lstm)(gates, c, h);
        Ok(())
    }

    /// GRU step from the input and hidden gate parts `gi`, `gh` (r, z, n; 3H each):
    /// `n = tanh(gi_n + s(gi_r + gh_r) gh_n)`, `h' = (1 - z) n + z h`.
    pub fn gru_cell(&self, gi: &[f32], gh: &[f32], h: &mut [f32]) -> Result<(), ShapeError> {
        let three = h.len().checked_mul(3);
        if Some(gi.len()) != three || Some(gh.len()) != three {
            return Err(ShapeError::Gates);
        }
        (self.gru)(gi, gh, h);
        Ok(())
    }
}

/// Checks the shapes, then runs a float kernel of `size`-byte weights.
fn float_matvec(
    kernel: FloatKernel,
    size: usize,
    w: &[u8],
    x: &[f32],
    y: &mut [f32],
    accumulate: bool,
) -> Result<(), ShapeError> {
    check_weights(w, size, x.len(), y.len())?;
    kernel(w, x, y, accumulate);
    Ok(())
}

/// The int8 checks after the weights' (either layout): one 4-byte scale per row, and scratch
/// for `cols` activations, which it returns.
fn int8_scratch<'s>(
    scales: &[u8],
    rows: usize,
    scratch: &'s mut [i16],
    cols: usize,
) -> Result<&'s mut [i16], ShapeError> {
    if Some(scales.len()) != rows.checked_mul(4) {
        return Err(ShapeError::Scales);
    }
    scratch.get_mut(..cols).ok_or(ShapeError::Scratch)
}

fn check_weights(w: &[u8], size: usize, cols: usize, rows: usize) -> Result<(), ShapeError> {
    match rows.checked_mul(cols).and_then(|n| n.checked_mul(size)) {
        Some(n) if n == w.len() => Ok(()),
        _ => Err(ShapeError::Weights),
    }
}

/// Quantises `x` symmetrically to integers in `-ACTIVATION_MAX..=ACTIVATION_MAX` (round to
/// nearest, ties to even) and returns the scale (`x ~ scale * xq`), `None` if `x` is not
/// finite. The error per element is at most `max|x| / (2 * 4095)`, 1.2e-4 of the largest
/// activation. Written to vectorise: the variants inline it under their target features.
#[inline(always)]
pub fn quantize_activations(x: &[f32], xq: &mut [i16]) -> Option<f32> {
    quantize_into(x, xq, ACTIVATION_MAX, |q| q as i16)
}

/// As [`quantize_activations`] to `-ACTIVATION_MAX_8BIT..=ACTIVATION_MAX_8BIT`, the
/// activations of the interleaved int8 layout. The error per element is at most
/// `max|x| / 254`.
#[inline(always)]
pub fn quantize_activations_8bit(x: &[f32], xq: &mut [i16]) -> Option<f32> {
    quantize_into(x, xq, ACTIVATION_MAX_8BIT, |q| q as i16)
}

/// The quantisation of [`quantize_activations`] to `-top..=top`, each integer stored through
/// `store` (as i16, or as a byte for a kernel that multiplies bytes).
#[inline(always)]
pub(crate) fn quantize_into<T>(
    x: &[f32],
    xq: &mut [T],
    top: i16,
    store: impl Fn(i32) -> T,
) -> Option<f32> {
    const L: usize = 16;
    let (mut max, mut special) = ([0f32; L], [0u32; L]);
    let chunks = x.chunks_exact(L);
    let tail = chunks.remainder();
    for c in chunks {
        for l in 0..L {
            max[l] = max[l].max(c[l].abs());
            // exponent all ones: infinity or NaN
            special[l] |= ((c[l].to_bits() & 0x7F80_0000) == 0x7F80_0000) as u32;
        }
    }
    let mut m = max.iter().fold(0f32, |a, &b| a.max(b));
    let mut bad = special.iter().fold(0, |a, &b| a | b);
    for &v in tail {
        m = m.max(v.abs());
        bad |= ((v.to_bits() & 0x7F80_0000) == 0x7F80_0000) as u32;
    }
    if bad != 0 {
        return None;
    }
    if m == 0.0 {
        xq.iter_mut().for_each(|q| *q = store(0));
        return Some(0.0);
    }
    let top = top as f32;
    let inv = top / m;
    // Adding and removing 1.5 * 2^23 rounds to the nearest integer, ties to even, for
    // |t| < 2^22 (here |t| <= 4095).
    const ROUND: f32 = 12_582_912.0;
    // After the addition the rounded integer sits in the low mantissa bits, so the bit
    // patterns' difference is it exactly: integer arithmetic that vectorises, where a
    // saturating float-to-int `as` did not.
    let round_bits = ROUND.to_bits() as i32;
    for (q, &v) in xq.iter_mut().zip(x) {
        let t = (v * inv).max(-top).min(top);
        *q = store((t + ROUND).to_bits() as i32 - round_bits);
    }
    Some(m / top)
}

/// Stores `d` into `y`, or adds it when accumulating.
#[inline(always)]
pub(crate) fn store(y: &mut f32, d: f32, accumulate: bool) {
    if accumulate {
        *y += d
    } else {
        *y = d
    }
}

/// The f32 value of little-endian bytes `b[0..4]`.
#[inline(always)]
pub(crate) fn le_f32(b: &[u8]) -> f32 {
    f32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

/// Row loop of a float kernel: `dot(row bytes, x)` per row (`size` bytes per weight).
#[inline(always)]
pub(crate) fn float_rows(
    w: &[u8],
    size: usize,
    x: &[f32],
    y: &mut [f32],
    accumulate: bool,
    dot: impl Fn(&[u8], &[f32]) -> f32,
) {
    let row_bytes = size * x.len();
    if row_bytes == 0 {
        y.iter_mut().for_each(|v| store(v, 0.0, accumulate));
        return;
    }
    for (yv, row) in y.iter_mut().zip(w.chunks_exact(row_bytes)) {
        store(yv, dot(row, x), accumulate);
    }
}

/// As [`float_rows`] over typed rows (`w` as `T` values, `x.len()` per row).
#[inline(always)]
pub(crate) fn typed_rows<T>(
    w: &[T],
    x: &[f32],
    y: &mut [f32],
    accumulate: bool,
    dot: impl Fn(&[T], &[f32]) -> f32,
) {
    if x.is_empty() {
        y.iter_mut().for_each(|v| store(v, 0.0, accumulate));
        return;
    }
    for (yv, row) in y.iter_mut().zip(w.chunks_exact(x.len())) {
        store(yv, dot(row, x), accumulate);
    }
}

/// Row loop of an int8 kernel: quantises `x` into `xq`, then `dot(row block, xq block)` is
/// the exact i32 sum of a block of at most [`INT_BLOCK`] columns. Every variant quantises
/// alike and moves each block's sum to f32 in the same order, so int8 results are
/// bit-identical across variants. A non-finite `x` gives NaN rows.
#[inline(always)]
pub(crate) fn int_rows(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
    dot: impl Fn(&[u8], &[i16]) -> i32,
) {
    let dot4 = |r: [&[u8]; 4], x: &[i16]| [dot(r[0], x), dot(r[1], x), dot(r[2], x), dot(r[3], x)];
    int_rows4(values, scales, x, xq, y, accumulate, |_| {}, &dot, dot4)
}

/// As [`int_rows`], four rows at a time through `dot4` (a variant can load the activations
/// once for four weight streams); `dot` takes the last `rows % 4`. Each row's blocks are
/// summed in the same order either way, so the results are the same bits. `arrange` may
/// reorder the quantised activations once per vector, for a variant whose dots read them in
/// another order (blocks of [`INT_BLOCK`] stay in place).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn int_rows4(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
    arrange: impl Fn(&mut [i16]),
    dot: impl Fn(&[u8], &[i16]) -> i32,
    dot4: impl Fn([&[u8]; 4], &[i16]) -> [i32; 4],
) {
    let Some(x_scale) = quantize_or_nan_rows(x, xq, y) else {
        return;
    };
    arrange(xq);
    int_rows4_quantised(values, scales, xq, x_scale, y, accumulate, dot, dot4)
}

/// [`quantize_activations`], or, for a non-finite `x`, every row of `y` set to NaN and `None`:
/// the start of every int8 row loop.
#[inline(always)]
pub(crate) fn quantize_or_nan_rows(x: &[f32], xq: &mut [i16], y: &mut [f32]) -> Option<f32> {
    nan_rows_unless(quantize_activations(x, xq), y)
}

/// `x` quantised to 8 bits ([`quantize_activations_8bit`]) as bytes, in the first `x.len()`
/// bytes of the i16 scratch `xq`, with the scale: for variants that multiply bytes. For a
/// non-finite `x`, every row of `y` set to NaN and `None`.
#[inline(always)]
pub(crate) fn quantize_8bit_bytes<'s>(
    x: &[f32],
    xq: &'s mut [i16],
    y: &mut [f32],
) -> Option<(&'s [i8], f32)> {
    // SAFETY: i8 has alignment 1 and every bit pattern is valid as i8 and as i16, so the
    // scratch's bytes can be viewed as 2 len i8; the view takes over the borrow of `xq`.
    let bytes =
        unsafe { core::slice::from_raw_parts_mut(xq.as_mut_ptr().cast::<i8>(), 2 * xq.len()) };
    let xb = bytes.get_mut(..x.len())?;
    let scale = nan_rows_unless(quantize_into(x, xb, ACTIVATION_MAX_8BIT, |q| q as i8), y)?;
    Some((xb, scale))
}

/// `scale`, or, when it is `None` (a non-finite input), every row of `y` set to NaN.
#[inline(always)]
pub(crate) fn nan_rows_unless(scale: Option<f32>, y: &mut [f32]) -> Option<f32> {
    if scale.is_none() {
        y.iter_mut().for_each(|v| *v = f32::NAN);
    }
    scale
}

/// The row loop of the interleaved layout for a variant whose products take i16 activations:
/// quantises `x` to 8 bits into `xq`, lets `arrange` reorder them (as for [`int_rows4`]; pieces
/// start on multiples of 64, so on every group boundary), then [`interleaved_groups`] with the
/// variant's `block_dot`. A non-finite `x` gives NaN rows.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn int_rows4_interleaved(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
    arrange: impl Fn(&mut [i16]),
    block_dot: impl Fn(&[u8], &[i16]) -> [i32; 4],
) {
    let Some(x_scale) = nan_rows_unless(quantize_activations_8bit(x, xq), y) else {
        return;
    };
    arrange(xq);
    interleaved_groups(values, scales, xq, x_scale, y, accumulate, block_dot)
}

/// The group loop of the interleaved layout on quantised activations: for each group of four
/// rows and each block of [`INT_BLOCK`] columns, `block_dot(bytes, xq block)` returns the four
/// rows' exact sums, `bytes` being the block's pieces (256 bytes per 64 columns, the last
/// piece's padding included). The same block sums and float epilogue as
/// [`int_rows4_quantised`], so the same bits as row-major weights with these activations.
#[inline(always)]
pub(crate) fn interleaved_groups<T>(
    values: &[u8],
    scales: &[u8],
    xq: &[T],
    x_scale: f32,
    y: &mut [f32],
    accumulate: bool,
    block_dot: impl Fn(&[u8], &[T]) -> [i32; 4],
) {
    let cols = xq.len();
    if cols == 0 {
        y.iter_mut().for_each(|v| store(v, 0.0, accumulate));
        return;
    }
    const PIECES: usize = 4 * ROWS4_PIECE;
    let group_bytes = cols.div_ceil(ROWS4_PIECE) * PIECES;
    let mut row_scales = scales.chunks_exact(4);
    for (group, out) in values.chunks_exact(group_bytes).zip(y.chunks_mut(4)) {
        let mut totals = [0f32; 4];
        let mut start = 0;
        while start < cols {
            let end = (start + INT_BLOCK).min(cols);
            // INT_BLOCK is a multiple of the piece width: blocks start on a piece.
            let bytes = group
                .get(start / ROWS4_PIECE * PIECES..end.div_ceil(ROWS4_PIECE) * PIECES)
                .unwrap_or(&[]);
            let sums = block_dot(bytes, &xq[start..end]);
            for (t, s) in totals.iter_mut().zip(sums) {
                *t += s as f32;
            }
            start = end;
        }
        for (yv, t) in out.iter_mut().zip(totals) {
            let s = row_scales.next().map_or(0.0, le_f32);
            store(yv, t * (s * x_scale), accumulate);
        }
    }
}

/// The row loop of [`int_rows4`] on activations already quantised (and arranged) into `xq`
/// with scale `x_scale`: a variant with its own loop for some rows hands the rest here.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn int_rows4_quantised(
    values: &[u8],
    scales: &[u8],
    xq: &[i16],
    x_scale: f32,
    y: &mut [f32],
    accumulate: bool,
    dot: impl Fn(&[u8], &[i16]) -> i32,
    dot4: impl Fn([&[u8]; 4], &[i16]) -> [i32; 4],
) {
    let cols = xq.len();
    if cols == 0 {
        y.iter_mut().for_each(|v| store(v, 0.0, accumulate));
        return;
    }
    let mut rows = values.chunks_exact(cols);
    let mut row_scales = scales.chunks_exact(4);
    let mut outputs = y.chunks_exact_mut(4);
    for group in &mut outputs {
        let (Some(r0), Some(r1), Some(r2), Some(r3)) =
            (rows.next(), rows.next(), rows.next(), rows.next())
        else {
            return;
        };
        let mut totals = [0f32; 4];
        let mut start = 0;
        while start < cols {
            let end = (start + INT_BLOCK).min(cols);
            let sums = dot4(
                [
                    &r0[start..end],
                    &r1[start..end],
                    &r2[start..end],
                    &r3[start..end],
                ],
                &xq[start..end],
            );
            for (t, s) in totals.iter_mut().zip(sums) {
                *t += s as f32;
            }
            start = end;
        }
        for (yv, t) in group.iter_mut().zip(totals) {
            let s = row_scales.next().map_or(0.0, le_f32);
            store(yv, t * (s * x_scale), accumulate);
        }
    }
    for ((yv, row), s) in outputs
        .into_remainder()
        .iter_mut()
        .zip(rows)
        .zip(row_scales)
    {
        let mut total = 0f32;
        for (rb, xb) in row.chunks(INT_BLOCK).zip(xq.chunks(INT_BLOCK)) {
            total += dot(rb, xb) as f32;
        }
        store(yv, total * (le_f32(s) * x_scale), accumulate);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rounding by the float bit patterns gives what rounding in floats and converting does:
    /// every integer and half-integer in range, ties to even, and values between.
    #[test]
    fn quantised_activations_round_to_nearest_even() {
        let top = ACTIVATION_MAX as f32;
        let mut x = [0f32; 4 * 4095 + 1];
        for (i, v) in x.iter_mut().enumerate() {
            // -4095 ... 4095 in half steps, so every tie occurs.
            *v = (i as f32 - (2 * 4095) as f32) * 0.5;
        }
        let mut q = [0i16; 4 * 4095 + 1];
        assert_eq!(quantize_activations(&x, &mut q), Some(1.0));
        for (&v, &qv) in x.iter().zip(&q) {
            let want = libm::rintf(v.clamp(-top, top)) as i16;
            assert_eq!(qv, want, "{v}");
        }
    }
}
