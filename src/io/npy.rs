//! .npy / .npz reading and writing of f32 matrices (f64 input is converted).

use anyhow::{bail, Context, Result};
use npyz::WriterBuilder;
use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

mod header;

/// A dense row-major array.
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

impl Array {
    /// Row `i` of a 2-D array.
    pub fn row(&self, i: usize) -> &[f32] {
        let cols = self.shape.get(1).copied().unwrap_or(1);
        &self.data[i * cols..(i + 1) * cols]
    }
}

/// Parses .npy bytes holding little-endian f32 or f64 (C order) into f32.
pub fn parse_npy(bytes: &[u8]) -> Result<Array> {
    let (header, data) = split_header(bytes)?;
    let header = header::parse(header)?;
    if header.fortran_order {
        bail!("Fortran-ordered arrays are not supported; save with C order");
    }
    let shape: Vec<usize> = header
        .shape
        .iter()
        .map(|&d| usize::try_from(d).context("array shape overflows"))
        .collect::<Result<_>>()?;
    let expected = shape
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .context("array shape overflows")?;
    let item = match header.descr.as_str() {
        "<f4" => 4,
        "<f8" => 8,
        other => bail!("unsupported dtype {other} (expected float32 or float64)"),
    };
    // Before allocating: the values the shape promises must be in the file.
    let available = (data.len() / item).min(expected);
    if available < expected {
        bail!("array data is truncated: {available} of {expected} values");
    }
    let data = &data[..expected * item];
    let data: Vec<f32> = if item == 4 {
        data.chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    } else {
        data.chunks_exact(8)
            .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f32)
            .collect()
    };
    Ok(Array { shape, data })
}

/// Splits a file into its header text and its data, after the magic, version and length.
fn split_header(bytes: &[u8]) -> Result<(&[u8], &[u8])> {
    const MAGIC: &[u8] = b"\x93NUMPY";
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        bail!("not a valid .npy file (no NUMPY magic)");
    }
    let (len, start): (usize, usize) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => bail!("not a valid .npy file (format version {v})"),
    };
    let end = start.saturating_add(len);
    let header = bytes
        .get(start..end)
        .context("not a valid .npy file (header truncated)")?;
    Ok((header, &bytes[end..]))
}

/// Reads an .npy file; errors name the file.
pub fn read_npy(path: &Path) -> Result<Array> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    parse_npy(&bytes).with_context(|| format!("{}: not a float .npy array", path.display()))
}

/// Reads every float array of an .npz archive (others are skipped).
pub fn read_npz(path: &Path) -> Result<BTreeMap<String, Array>> {
    let file =
        std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
    let mut zip = zip::ZipArchive::new(file)
        .with_context(|| format!("{}: not an .npz archive", path.display()))?;
    let mut out = BTreeMap::new();
    for i in 0..zip.len() {
        let mut entry = zip.by_index(i)?;
        let name = entry.name().trim_end_matches(".npy").to_string();
        let mut bytes = Vec::new();
        entry
            .read_to_end(&mut bytes)
            .with_context(|| format!("{}: entry {name}", path.display()))?;
        if let Ok(a) = parse_npy(&bytes) {
            out.insert(name, a);
        }
    }
    Ok(out)
}

/// .npy bytes of an f32 array.
pub fn npy_bytes(shape: &[usize], data: &[f32]) -> Result<Vec<u8>> {
    let mut buf = Vec::new();
    let shape: Vec<u64> = shape.iter().map(|&d| d as u64).collect();
    let mut w = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&shape)
        .writer(&mut buf)
        .begin_nd()?;
    w.extend(data.iter().copied())?;
    w.finish()?;
    Ok(buf)
}

/// Writes an f32 array atomically.
pub fn write_npy(path: &Path, shape: &[usize], data: &[f32]) -> Result<()> {
    crate::io::files::write_atomic(path, &npy_bytes(shape, data)?)
}
