//! No memory bombs: a header that claims 2^40 frames, samples, elements or bytes never makes a
//! reader allocate beyond what the file can hold. Each crafted file is parsed under a counting
//! allocator (tests/common/counting_alloc.rs); the parse must fail (or succeed) with a peak of
//! live heap bytes within `BUDGET_PER_BYTE` times the file's size plus `BUDGET_FIXED`.
//!
//! The budget: a reader may hold the file, its decoded values (an f32 per 2-byte sample, an
//! f64 per 2-character BVH value: 4x) and a copy while converting; the BVH lexer's line index
//! takes 16 bytes per line, so for a file of empty lines 16 bytes per byte, twice that while
//! it grows. Hence 40x the file, plus 1 MiB for fixed tables. A bomb that believed its
//! header would need gigabytes to terabytes.

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
#[path = "common/torch_zip.rs"]
mod torch_zip;
use counting_alloc::{measure, Counting};
use torch_zip::{rezip, unzip};

#[global_allocator]
static GLOBAL: Counting = Counting;

const BUDGET_PER_BYTE: usize = 40;
const BUDGET_FIXED: usize = 1 << 20;
const HUGE: u64 = 1 << 40;

/// Parses `bytes` with `parse` under the counting allocator; asserts the peak is in budget.
/// Returns whether the parse succeeded.
fn within_budget<T, E: std::fmt::Display>(
    what: &str,
    bytes: &[u8],
    parse: impl FnOnce(&[u8]) -> Result<T, E>,
) -> bool {
    let run = measure(|| parse(bytes).map(|_| ()).map_err(|e| e.to_string()));
    let budget = BUDGET_PER_BYTE * bytes.len() + BUDGET_FIXED;
    eprintln!(
        "{what}: {} bytes, peak {} bytes ({}), budget {budget}",
        bytes.len(),
        run.peak_bytes,
        match &run.value {
            Ok(()) => "parsed".to_string(),
            Err(e) => format!("error: {e}"),
        }
    );
    assert!(
        run.peak_bytes <= budget,
        "{what}: a {}-byte file made the reader hold {} bytes",
        bytes.len(),
        run.peak_bytes
    );
    run.value.is_ok()
}

/// A 16-bit mono WAV header whose data chunk claims `data_len` bytes, followed by `actual`.
fn wav(data_len: u32, actual: &[u8]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(b"RIFF");
    b.extend_from_slice(&data_len.wrapping_add(36).to_le_bytes());
    b.extend_from_slice(b"WAVEfmt ");
    b.extend_from_slice(&16u32.to_le_bytes());
    b.extend_from_slice(&1u16.to_le_bytes()); // PCM
    b.extend_from_slice(&1u16.to_le_bytes()); // mono
    b.extend_from_slice(&16000u32.to_le_bytes());
    b.extend_from_slice(&32000u32.to_le_bytes());
    b.extend_from_slice(&2u16.to_le_bytes());
    b.extend_from_slice(&16u16.to_le_bytes());
    b.extend_from_slice(b"data");
    b.extend_from_slice(&data_len.to_le_bytes());
    b.extend_from_slice(actual);
    b
}

#[test]
fn wav_headers_that_claim_gigabytes() {
    let samples = vec![0x11u8; 2000];
    let ok = within_budget(
        "WAV claiming 4 GB of samples",
        &wav(0xFFFF_FFF0, &samples),
        stylegestures::audio::parse_wav,
    );
    assert!(!ok, "a WAV shorter than its header is an error");
    // An honest file of the same size parses within the same budget.
    assert!(within_budget(
        "honest WAV",
        &wav(2000, &samples),
        stylegestures::audio::parse_wav
    ));
}

/// A BVH of `joints` chained joints (3 rotation channels each) that claims `frames` frames,
/// followed by `body`.
fn bvh(joints: usize, frames: u64, body: &str) -> Vec<u8> {
    let mut s = String::from(
        "HIERARCHY\nROOT J0\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n",
    );
    for j in 1..joints {
        s.push_str(&format!(
            "JOINT J{j}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
        ));
    }
    s.push_str("End Site\n{\nOFFSET 0 1 0\n}\n");
    for _ in 0..joints {
        s.push_str("}\n");
    }
    s.push_str(&format!(
        "MOTION\nFrames: {frames}\nFrame Time: 0.05\n{body}"
    ));
    s.into_bytes()
}

#[test]
fn bvh_headers_that_claim_2_to_the_40_frames() {
    let parse = |b: &[u8]| stylegestures::motion::bvh::Bvh::parse(std::str::from_utf8(b).unwrap());
    // Two real frames under a claim of 2^40.
    let two = format!("{0}\n{0}\n", ["0"; 3].join(" "));
    within_budget("BVH claiming 2^40 frames", &bvh(1, HUGE, &two), parse);
    // Many joints and many short lines: a buffer sized lines x channels would be huge.
    let lines = "\n".repeat(200_000);
    within_budget(
        "BVH, 300 channels, 200k empty lines",
        &bvh(100, HUGE, &lines),
        parse,
    );
    let short = "0\n".repeat(100_000);
    within_budget(
        "BVH, 300 channels, 100k one-value lines",
        &bvh(100, HUGE, &short),
        parse,
    );
}

/// A version-1 .npy of `<f4` with the given shape text, followed by `data`.
fn npy(shape: &str, data: &[u8]) -> Vec<u8> {
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend_from_slice(&(header.len() as u16).to_le_bytes());
    b.extend_from_slice(header.as_bytes());
    b.extend_from_slice(data);
    b
}

#[test]
fn npy_headers_that_claim_2_to_the_40_elements() {
    let parse = stylegestures::io::npy::parse_npy;
    let data = [0u8; 64];
    for shape in [
        "(1099511627776,)",
        "(1048576, 1048576)",
        "(4294967296, 256)",
    ] {
        let ok = within_budget(&format!("npy of shape {shape}"), &npy(shape, &data), parse);
        assert!(!ok, "{shape}: 16 values cannot fill the shape");
    }
    assert!(within_budget("honest npy", &npy("(4, 4)", &data), parse));
}

/// Sets the uncompressed size of every zip entry whose name ends with `suffix`, in its local
/// header and in the central directory.
fn claim_entry_size(zip: &mut [u8], suffix: &[u8], size: u32) {
    let mut i = 0;
    while i + 46 <= zip.len() {
        let (sig, name_len_at, size_at, name_at) = match &zip[i..i + 4] {
            b"PK\x03\x04" => ("local", 26, 22, 30),
            b"PK\x01\x02" => ("central", 28, 24, 46),
            _ => {
                i += 1;
                continue;
            }
        };
        let _ = sig;
        let n = u16::from_le_bytes([zip[i + name_len_at], zip[i + name_len_at + 1]]) as usize;
        if zip[i + name_at..i + name_at + n].ends_with(suffix) {
            zip[i + size_at..i + size_at + 4].copy_from_slice(&size.to_le_bytes());
        }
        i += 4;
    }
}

fn tiny_checkpoint() -> Vec<u8> {
    std::fs::read(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/stylegestures/tiny_trainer_ckpt/save_0k1.pkg"),
    )
    .unwrap()
}

#[test]
fn torch_checkpoints_that_claim_huge_entries_and_storages() {
    let parse = stylegestures::import::torch::load_state_dict_from_bytes;
    let honest = tiny_checkpoint();
    assert!(within_budget("honest torch checkpoint", &honest, parse));

    // The zip directory claims 4 GB for the pickle.
    let mut lying = honest.clone();
    claim_entry_size(&mut lying, b"data.pkl", 0xFFFF_FFF0);
    within_budget("zip entry claiming 4 GB", &lying, parse);

    // The pickle claims a storage of 2^40 floats: the first storage's element count (the int
    // after 'cpu' and its memo put in the persistent id) becomes LONG1 2^40.
    let mut entries = unzip(&honest);
    let pkl = entries
        .iter_mut()
        .find(|(n, _)| n.ends_with("data.pkl"))
        .unwrap();
    let b = &pkl.1;
    let at = b
        .windows(5)
        .position(|w| w == b"cpuq\n")
        .expect("the 'cpu' string")
        + 5;
    let int_len = match b[at] {
        b'K' => 2,
        b'M' => 3,
        b'J' => 5,
        op => panic!("opcode {op} after 'cpu'"),
    };
    let mut out = b[..at].to_vec();
    out.extend_from_slice(b"\x8a\x06");
    out.extend_from_slice(&HUGE.to_le_bytes()[..6]);
    out.extend_from_slice(&b[at + int_len..]);
    pkl.1 = out;
    let ok = within_budget(
        "pickle claiming 2^40-float storages",
        &rezip(&entries),
        parse,
    );
    assert!(!ok, "storages smaller than claimed are an error");
}

#[test]
fn blobs_that_claim_huge_tensors_are_read_in_place() {
    // Loading is zero-copy: the blob is validated where it lies, with no allocation at all.
    let blob = stylegestures::flow::synthesis::DEFAULT_MODEL.to_vec();
    let run = measure(|| stylegestures_runtime::Model::from_bytes(&blob).is_ok());
    assert!(run.value);
    assert_eq!(run.allocations, 0, "loading a blob allocated");
    let mut cut = blob.clone();
    cut.truncate(blob.len() / 3);
    let run = measure(|| stylegestures_runtime::Model::from_bytes(&cut).is_err());
    assert!(run.value);
    assert_eq!(run.allocations, 0);
}
