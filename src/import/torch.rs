//! Reading `torch.save` checkpoints (the zip format of torch >= 1.6) without Python.
//!
//! A checkpoint is a zip archive whose entries sit under one top folder (any name): `data.pkl`
//! (the pickled object), `data/<key>` (raw little-endian tensor storages), `byteorder`,
//! `version`, ... The pickle is read by the non-executing reader in [`super::pickle`]; tensors
//! are `torch._utils._rebuild_tensor_v2(storage, offset, size, stride, ...)` calls whose storage
//! is a persistent id `('storage', torch.<Type>Storage, '<key>', '<location>', numel)`.
//!
//! [`load_state_dict`] accepts a bare state dict (`torch.save(model.state_dict())`) or the
//! StyleGestures trainer's checkpoint dict `{global_step, graph, optim, criterion}`, of which it
//! takes `graph`. Every tensor is converted to `f32`.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use anyhow::{anyhow, bail, ensure, Context, Result};

use super::pickle::{self, Value};

/// One tensor of a state dict, converted to `f32`, row-major (C order) in `shape`.
#[derive(Debug, Clone, PartialEq)]
pub struct TorchTensor {
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

impl TorchTensor {
    /// Number of elements (the product of `shape`; 1 for a scalar).
    pub fn numel(&self) -> usize {
        self.shape.iter().product()
    }
}

/// The tensors of a state dict in the file's order, with lookup by name.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StateDict {
    entries: Vec<(String, TorchTensor)>,
    index: HashMap<String, usize>,
}

impl StateDict {
    /// Number of tensors.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    pub fn get(&self, name: &str) -> Option<&TorchTensor> {
        self.index.get(name).map(|&i| &self.entries[i].1)
    }

    pub fn contains_key(&self, name: &str) -> bool {
        self.index.contains_key(name)
    }

    /// Like [`get`](Self::get), but a missing key is an error naming it.
    pub fn require(&self, name: &str) -> Result<&TorchTensor> {
        self.get(name)
            .ok_or_else(|| anyhow!("state dict has no tensor named `{name}`"))
    }

    /// Tensor names in the file's order.
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.entries.iter().map(|(k, _)| k.as_str())
    }

    /// `(name, tensor)` pairs in the file's order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &TorchTensor)> {
        self.entries.iter().map(|(k, t)| (k.as_str(), t))
    }

    /// Add a tensor at the end; an existing name is an error.
    pub fn insert(&mut self, name: String, tensor: TorchTensor) -> Result<()> {
        ensure!(
            !self.index.contains_key(&name),
            "duplicate tensor name `{name}`"
        );
        self.index.insert(name.clone(), self.entries.len());
        self.entries.push((name, tensor));
        Ok(())
    }

    /// The `(name, tensor)` pairs in the file's order.
    pub fn into_entries(self) -> Vec<(String, TorchTensor)> {
        self.entries
    }
}

impl IntoIterator for StateDict {
    type Item = (String, TorchTensor);
    type IntoIter = std::vec::IntoIter<(String, TorchTensor)>;
    fn into_iter(self) -> Self::IntoIter {
        self.entries.into_iter()
    }
}

/// Load the state dict of a torch checkpoint file (bare state dict or trainer dict with
/// `graph`). Errors name the file.
pub fn load_state_dict(path: &Path) -> Result<StateDict> {
    let inner = || -> Result<StateDict> {
        let file = File::open(path).context("cannot open file")?;
        load_state_dict_from_reader(BufReader::new(file))
    };
    inner().with_context(|| format!("reading torch checkpoint {}", path.display()))
}

/// [`load_state_dict`] on the bytes of a checkpoint held in memory.
pub fn load_state_dict_from_bytes(bytes: &[u8]) -> Result<StateDict> {
    load_state_dict_from_reader(std::io::Cursor::new(bytes))
}

/// [`load_state_dict`] on any seekable reader positioned anywhere (it is rewound first).
pub fn load_state_dict_from_reader<R: Read + Seek>(mut reader: R) -> Result<StateDict> {
    sniff(&mut reader)?;
    // No entry of a stored (uncompressed) archive holds more bytes than the archive itself:
    // what a header claims beyond that is never allocated up front.
    let archive_len = reader.seek(SeekFrom::End(0)).context("seeking")?;
    reader.seek(SeekFrom::Start(0)).context("seeking")?;
    let mut zip = zip::ZipArchive::new(reader).context("not a readable zip archive")?;
    let zip = &mut Archive {
        zip: &mut zip,
        len: archive_len,
    };

    let pkl_name = find_data_pkl(zip.zip)?;
    let prefix = pkl_name[..pkl_name.len() - "data.pkl".len()].to_string();

    let byteorder_name = format!("{prefix}byteorder");
    if zip.zip.index_for_name(&byteorder_name).is_some() {
        let b = read_entry(zip, &byteorder_name, 64)?;
        let s = String::from_utf8_lossy(&b);
        ensure!(
            s.trim() == "little",
            "byteorder entry says `{}`; only little-endian checkpoints are supported",
            s.trim()
        );
    }

    let pkl = read_entry(zip, &pkl_name, usize::MAX)?;
    let root = pickle::parse(&pkl).with_context(|| format!("parsing {pkl_name}"))?;
    drop(pkl);

    let dict = select_state_dict(&root)?;
    let specs = tensor_specs(dict)?;
    build_tensors(zip, &prefix, specs)
}

/// Reject what is clearly not a zip checkpoint with a useful message, then rewind.
fn sniff<R: Read + Seek>(reader: &mut R) -> Result<()> {
    reader.seek(SeekFrom::Start(0)).context("seeking")?;
    let mut head = Vec::with_capacity(512);
    reader
        .by_ref()
        .take(512)
        .read_to_end(&mut head)
        .context("reading file header")?;
    reader.seek(SeekFrom::Start(0)).context("seeking")?;
    if head.is_empty() {
        bail!("empty file: not a torch checkpoint");
    }
    if head.starts_with(b"PK") {
        return Ok(());
    }
    let is_tar = head.len() >= 262 && &head[257..262] == b"ustar";
    if head[0] == 0x80 || is_tar {
        bail!("legacy non-zip torch format; re-save with torch >= 1.6");
    }
    bail!("not a torch checkpoint: no zip signature at the start of the file");
}

/// The name of the `data.pkl` entry: `data.pkl` or `<top>/data.pkl`.
fn find_data_pkl<R: Read + Seek>(zip: &zip::ZipArchive<R>) -> Result<String> {
    let mut found: Vec<&str> = zip
        .file_names()
        .filter(|n| {
            *n == "data.pkl"
                || (n.ends_with("/data.pkl")
                    && n.matches('/').count() == 1
                    && n.len() > "/data.pkl".len())
        })
        .collect();
    found.sort_unstable();
    match found.as_slice() {
        [] => bail!("zip archive has no data.pkl entry: not a torch checkpoint"),
        [one] => Ok(one.to_string()),
        more => bail!(
            "zip archive has several data.pkl entries ({})",
            more.join(", ")
        ),
    }
}

/// An open zip archive and its length in bytes.
struct Archive<'a, R> {
    zip: &'a mut zip::ZipArchive<R>,
    len: u64,
}

/// Read a whole entry, refusing more than `max` bytes. The buffer starts at the entry's
/// declared size, but never beyond the archive's length.
fn read_entry<R: Read + Seek>(zip: &mut Archive<'_, R>, name: &str, max: usize) -> Result<Vec<u8>> {
    let file = zip.zip.by_name(name).with_context(|| {
        format!("cannot open zip entry {name} (torch writes stored, uncompressed entries)")
    })?;
    let declared = file.size().min(zip.len);
    let mut out = Vec::with_capacity(usize::try_from(declared).unwrap_or(0).min(max));
    file.take((max as u64).saturating_add(1))
        .read_to_end(&mut out)
        .with_context(|| format!("reading zip entry {name}"))?;
    ensure!(
        out.len() <= max,
        "zip entry {name} is larger than {max} bytes"
    );
    Ok(out)
}

/// The state dict inside the pickled root object.
fn select_state_dict(root: &Value) -> Result<&Value> {
    let root = root.unbuilt();
    ensure!(
        matches!(root, Value::Dict(_)),
        "the pickled object is not a dict (found {}), so it is not a state dict",
        kind(root)
    );
    for key in ["graph", "state_dict"] {
        if let Some(v) = root.dict_get(key) {
            let v = v.unbuilt();
            ensure!(
                matches!(v, Value::Dict(_)),
                "`{key}` entry is not a dict (found {})",
                kind(v)
            );
            return Ok(v);
        }
    }
    Ok(root)
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::None => "None",
        Value::Bool(_) => "bool",
        Value::Int(_) => "int",
        Value::Float(_) => "float",
        Value::Str(_) => "str",
        Value::Bytes(_) => "bytes",
        Value::Tuple(_) => "tuple",
        Value::List(_) => "list",
        Value::Dict(_) => "dict",
        Value::Global { .. } => "global",
        Value::Reduce { .. } => "call",
        Value::PersId(_) => "persistent id",
        Value::Build { .. } => "built object",
    }
}

/// Element types of torch storages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Dtype {
    F32,
    F64,
    F16,
    BF16,
    I64,
    I32,
    I16,
    I8,
    U8,
    Bool,
}

impl Dtype {
    fn from_storage(name: &str) -> Option<Dtype> {
        Some(match name {
            "FloatStorage" => Dtype::F32,
            "DoubleStorage" => Dtype::F64,
            "HalfStorage" => Dtype::F16,
            "BFloat16Storage" => Dtype::BF16,
            "LongStorage" => Dtype::I64,
            "IntStorage" => Dtype::I32,
            "ShortStorage" => Dtype::I16,
            "CharStorage" => Dtype::I8,
            "ByteStorage" => Dtype::U8,
            "BoolStorage" => Dtype::Bool,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Dtype::F64 | Dtype::I64 => 8,
            Dtype::F32 | Dtype::I32 => 4,
            Dtype::F16 | Dtype::BF16 | Dtype::I16 => 2,
            Dtype::I8 | Dtype::U8 | Dtype::Bool => 1,
        }
    }

    /// Convert little-endian raw bytes (a multiple of `size()` long) to f32.
    fn to_f32(self, raw: &[u8]) -> Vec<f32> {
        fn conv<const N: usize>(raw: &[u8], f: impl Fn([u8; N]) -> f32) -> Vec<f32> {
            raw.chunks_exact(N)
                .map(|c| {
                    let mut a = [0u8; N];
                    a.copy_from_slice(c);
                    f(a)
                })
                .collect()
        }
        match self {
            Dtype::F32 => conv::<4>(raw, f32::from_le_bytes),
            Dtype::F64 => conv::<8>(raw, |b| f64::from_le_bytes(b) as f32),
            Dtype::F16 => conv::<2>(raw, |b| half::f16::from_le_bytes(b).to_f32()),
            Dtype::BF16 => conv::<2>(raw, |b| half::bf16::from_le_bytes(b).to_f32()),
            Dtype::I64 => conv::<8>(raw, |b| i64::from_le_bytes(b) as f32),
            Dtype::I32 => conv::<4>(raw, |b| i32::from_le_bytes(b) as f32),
            Dtype::I16 => conv::<2>(raw, |b| i16::from_le_bytes(b) as f32),
            Dtype::I8 => conv::<1>(raw, |b| b[0] as i8 as f32),
            Dtype::U8 => conv::<1>(raw, |b| b[0] as f32),
            Dtype::Bool => conv::<1>(raw, |b| (b[0] != 0) as u8 as f32),
        }
    }
}

/// Where a tensor's values live, as the pickle describes them.
#[derive(Debug)]
struct TensorSpec {
    name: String,
    storage_key: String,
    dtype: Dtype,
    storage_numel: usize,
    offset: usize,
    size: Vec<usize>,
    stride: Vec<usize>,
}

fn tensor_specs(dict: &Value) -> Result<Vec<TensorSpec>> {
    let Value::Dict(items) = dict else {
        bail!("state dict is not a dict");
    };
    let mut seen = HashMap::new();
    let mut specs = Vec::with_capacity(items.len());
    for (k, v) in items {
        let name = k
            .as_str()
            .ok_or_else(|| anyhow!("state dict key is a {}, not a string", kind(k)))?;
        ensure!(
            seen.insert(name, ()).is_none(),
            "state dict key `{name}` appears twice"
        );
        let spec = tensor_spec(name, v).with_context(|| format!("state dict entry `{name}`"))?;
        specs.push(spec);
    }
    Ok(specs)
}

fn call_parts(v: &Value) -> Option<(&str, &str, &[Value])> {
    match v {
        Value::Reduce { func, args } => match (func.as_ref(), args.as_ref()) {
            (Value::Global { module, name }, Value::Tuple(a)) => Some((module, name, a)),
            _ => None,
        },
        _ => None,
    }
}

fn tensor_spec(name: &str, v: &Value) -> Result<TensorSpec> {
    let mut v = v.unbuilt();
    // Unwrap parameter / subclass wrappers around the plain tensor rebuild.
    for _ in 0..8 {
        match call_parts(v) {
            Some(("torch._utils", "_rebuild_parameter" | "_rebuild_parameter_with_state", a))
                if !a.is_empty() =>
            {
                v = a[0].unbuilt();
            }
            Some(("torch._utils", "_rebuild_tensor_v2" | "_rebuild_tensor", a)) => {
                return rebuild_tensor(name, a);
            }
            Some((m, n, _)) => {
                bail!("not a plain tensor: built by {m}.{n}, which is not supported")
            }
            None => bail!("value is a {}, not a tensor", kind(v)),
        }
    }
    bail!("tensor wrapped too deeply")
}

fn non_negative(v: &Value, what: &str) -> Result<usize> {
    let i = v
        .as_int()
        .ok_or_else(|| anyhow!("{what} is a {}, not an int", kind(v)))?;
    usize::try_from(i).map_err(|_| anyhow!("{what} is negative ({i})"))
}

fn int_tuple(v: &Value, what: &str) -> Result<Vec<usize>> {
    let Value::Tuple(items) = v else {
        bail!("{what} is a {}, not a tuple", kind(v));
    };
    items.iter().map(|x| non_negative(x, what)).collect()
}

fn rebuild_tensor(name: &str, a: &[Value]) -> Result<TensorSpec> {
    ensure!(
        a.len() >= 4,
        "_rebuild_tensor_v2 has {} arguments, expected at least 4",
        a.len()
    );
    let Value::PersId(pid) = a[0].unbuilt() else {
        bail!("tensor storage is a {}, not a persistent id", kind(&a[0]));
    };
    let Value::Tuple(p) = pid.as_ref() else {
        bail!("storage persistent id is a {}, not a tuple", kind(pid));
    };
    ensure!(
        p.len() >= 5 && p[0].as_str() == Some("storage"),
        "storage persistent id is not ('storage', type, key, location, numel)"
    );
    let storage_type = match &p[1] {
        Value::Global { module, name } if module == "torch" => name.as_str(),
        other => bail!(
            "storage type is a {}, not a torch storage class",
            kind(other)
        ),
    };
    let dtype = Dtype::from_storage(storage_type)
        .ok_or_else(|| anyhow!("unsupported storage type torch.{storage_type}"))?;
    let storage_key = p[2]
        .as_str()
        .ok_or_else(|| anyhow!("storage key is a {}, not a string", kind(&p[2])))?
        .to_string();
    ensure!(
        !storage_key.is_empty()
            && !storage_key.contains(['/', '\\'])
            && storage_key != ".."
            && storage_key != ".",
        "storage key `{storage_key}` is not a plain entry name"
    );
    let storage_numel = non_negative(&p[4], "storage numel")?;
    let offset = non_negative(&a[1], "storage offset")?;
    let size = int_tuple(&a[2], "tensor size")?;
    let stride = int_tuple(&a[3], "tensor stride")?;
    ensure!(
        size.len() == stride.len(),
        "tensor size has {} dimensions but stride has {}",
        size.len(),
        stride.len()
    );
    Ok(TensorSpec {
        name: name.to_string(),
        storage_key,
        dtype,
        storage_numel,
        offset,
        size,
        stride,
    })
}

/// Check that a view fits its storage; returns its element count.
fn check_view(s: &TensorSpec) -> Result<usize> {
    let numel = s
        .size
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .ok_or_else(|| anyhow!("tensor size {:?} overflows", s.size))?;
    if numel == 0 {
        return Ok(0);
    }
    let mut last = s.offset;
    for (&d, &st) in s.size.iter().zip(&s.stride) {
        last = (d - 1)
            .checked_mul(st)
            .and_then(|x| x.checked_add(last))
            .ok_or_else(|| {
                anyhow!(
                    "tensor view size {:?} stride {:?} overflows",
                    s.size,
                    s.stride
                )
            })?;
    }
    ensure!(
        last < s.storage_numel,
        "tensor view (offset {}, size {:?}, stride {:?}) reaches element {last} of a storage with {} elements",
        s.offset,
        s.size,
        s.stride,
        s.storage_numel
    );
    ensure!(
        numel <= s.storage_numel,
        "tensor view has {numel} elements but its storage only {} (broadcast/overlapping strides are not supported)",
        s.storage_numel
    );
    Ok(numel)
}

/// Copy the view out of a converted storage in row-major order.
fn gather(storage: &[f32], s: &TensorSpec, numel: usize) -> Vec<f32> {
    if numel == 0 {
        return Vec::new();
    }
    // Row-major contiguous: one slice copy.
    let mut expect = 1usize;
    let mut contiguous = true;
    for (&d, &st) in s.size.iter().zip(&s.stride).rev() {
        if d != 1 && st != expect {
            contiguous = false;
            break;
        }
        expect = expect.saturating_mul(d);
    }
    if contiguous {
        return storage[s.offset..s.offset + numel].to_vec();
    }
    // Dimensions of size 1 do not move through the storage (and their stride may be anything),
    // so leave them out. For the rest, check_view bounded (size - 1) * stride by the storage.
    let dims: Vec<(usize, usize)> = s
        .size
        .iter()
        .zip(&s.stride)
        .filter(|(&d, _)| d != 1)
        .map(|(&d, &st)| (d, st))
        .collect();
    let mut out = Vec::with_capacity(numel);
    let mut idx = vec![0usize; dims.len()];
    let mut pos = s.offset;
    for _ in 0..numel {
        out.push(storage[pos]);
        // Advance the multi-index (last dimension fastest).
        for (ax, &(d, st)) in dims.iter().enumerate().rev() {
            idx[ax] += 1;
            if idx[ax] < d {
                pos += st;
                break;
            }
            pos -= st * (d - 1);
            idx[ax] = 0;
        }
    }
    out
}

fn build_tensors<R: Read + Seek>(
    zip: &mut Archive<'_, R>,
    prefix: &str,
    specs: Vec<TensorSpec>,
) -> Result<StateDict> {
    // Validate every view before reading any storage.
    let numels = specs
        .iter()
        .map(|s| check_view(s).with_context(|| format!("state dict entry `{}`", s.name)))
        .collect::<Result<Vec<_>>>()?;

    // Group the tensors by storage so that each storage is read and converted once.
    let mut by_storage: HashMap<&str, Vec<usize>> = HashMap::new();
    let mut order: Vec<&str> = Vec::new();
    for (i, s) in specs.iter().enumerate() {
        let e = by_storage.entry(s.storage_key.as_str()).or_default();
        if e.is_empty() {
            order.push(s.storage_key.as_str());
        }
        e.push(i);
    }

    let mut out: Vec<Option<Vec<f32>>> = vec![None; specs.len()];
    for key in order {
        let users = &by_storage[key];
        let first = &specs[users[0]];
        for &u in &users[1..] {
            ensure!(
                specs[u].dtype == first.dtype && specs[u].storage_numel == first.storage_numel,
                "tensors `{}` and `{}` share storage {key} but disagree on its type or size",
                first.name,
                specs[u].name
            );
        }
        let entry = format!("{prefix}data/{key}");
        let expected = first
            .storage_numel
            .checked_mul(first.dtype.size())
            .ok_or_else(|| anyhow!("storage {key}: size overflows"))?;
        let raw = read_entry(zip, &entry, expected)
            .with_context(|| format!("storage of tensor `{}`", first.name))?;
        ensure!(
            raw.len() == expected,
            "storage entry {entry} (tensor `{}`) has {} bytes, expected {expected} ({} x {} bytes)",
            first.name,
            raw.len(),
            first.storage_numel,
            first.dtype.size()
        );
        let storage = first.dtype.to_f32(&raw);
        drop(raw);
        for &u in users {
            out[u] = Some(gather(&storage, &specs[u], numels[u]));
        }
    }

    let mut sd = StateDict::default();
    for (spec, data) in specs.into_iter().zip(out) {
        let data =
            data.ok_or_else(|| anyhow!("internal: tensor `{}` was not filled", spec.name))?;
        sd.insert(
            spec.name,
            TorchTensor {
                shape: spec.size,
                data,
            },
        )?;
    }
    Ok(sd)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(offset: usize, size: &[usize], stride: &[usize], storage_numel: usize) -> TensorSpec {
        TensorSpec {
            name: "t".into(),
            storage_key: "0".into(),
            dtype: Dtype::F32,
            storage_numel,
            offset,
            size: size.to_vec(),
            stride: stride.to_vec(),
        }
    }

    #[test]
    fn gather_transposed_and_offset() {
        let storage: Vec<f32> = (0..7).map(|x| x as f32).collect();
        // 2x3 transposed view of a 3x2 matrix starting at element 1.
        let s = spec(1, &[2, 3], &[1, 2], 7);
        let n = check_view(&s).unwrap();
        assert_eq!(gather(&storage, &s, n), vec![1., 3., 5., 2., 4., 6.]);
        let s = spec(1, &[3, 2], &[2, 1], 7);
        let n = check_view(&s).unwrap();
        assert_eq!(gather(&storage, &s, n), vec![1., 2., 3., 4., 5., 6.]);
        let s = spec(0, &[], &[], 7);
        assert_eq!(gather(&storage, &s, check_view(&s).unwrap()), vec![0.]);
    }

    #[test]
    fn view_checks() {
        assert!(check_view(&spec(2, &[3, 2], &[2, 1], 7)).is_err());
        assert!(check_view(&spec(0, &[4], &[0], 1)).is_err());
        assert!(check_view(&spec(0, &[usize::MAX, 2], &[1, 1], 7)).is_err());
        assert!(check_view(&spec(0, &[2, usize::MAX / 2], &[usize::MAX / 2, 3], 7)).is_err());
        assert_eq!(check_view(&spec(100, &[0, 5], &[5, 1], 0)).unwrap(), 0);
    }

    #[test]
    fn dtype_conversion() {
        assert_eq!(Dtype::F64.to_f32(&1.5f64.to_le_bytes()), vec![1.5]);
        assert_eq!(
            Dtype::F16.to_f32(&half::f16::from_f32(-2.0).to_le_bytes()),
            vec![-2.0]
        );
        assert_eq!(Dtype::I64.to_f32(&(-3i64).to_le_bytes()), vec![-3.0]);
        assert_eq!(Dtype::Bool.to_f32(&[0, 2]), vec![0.0, 1.0]);
    }
}
