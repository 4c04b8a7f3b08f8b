//! The bad-input table of docs/bad-input.md, host commands: for every input class the
//! `stylegestures` binary reads (weight blob, WAV, BVH, npy, PyTorch checkpoint, hparams JSON)
//! and every fault (missing, empty, truncated, wrong type, absurd sizes, NaN, wrong shapes),
//! the command fails with exit code 1 and one line on stderr that names the file, and leaves
//! no output file behind. The messages must be the ones the table shows; with
//! `STYLEGESTURES_BLESS=1` this test rewrites its section of the table instead.
//! (Training checkpoints and config TOML: train/tests/bad_input.rs.)

mod common;
use common::*;
#[path = "common/bad_input_table.rs"]
mod bad_input_table;
use bad_input_table::{check_doc_section, normalise, table};
use std::path::{Path, PathBuf};
use std::process::Command;
use stylegestures::flow::export::Quant;

/// One row of the table.
struct Case {
    input: &'static str,
    fault: &'static str,
    /// The file the message must name.
    file: PathBuf,
    /// The command, with `out` as its output.
    command: Command,
    out: PathBuf,
}

fn write(path: &Path, bytes: impl AsRef<[u8]>) -> PathBuf {
    std::fs::write(path, bytes).unwrap();
    path.to_path_buf()
}

fn speech_wav() -> PathBuf {
    root().join("examples/speech.wav")
}

/// Rewrites the trailing CRC-32 of a blob whose body was changed.
fn fix_crc(blob: &mut Vec<u8>) {
    let body = blob.len() - 4;
    let crc = stylegestures_weights::crc32(&blob[..body]);
    blob.truncate(body);
    blob.extend_from_slice(&crc.to_le_bytes());
}

/// A 16 kHz mono float WAV of `samples`.
fn float_wav(samples: &[f32]) -> Vec<u8> {
    let data: Vec<u8> = samples.iter().flat_map(|s| s.to_le_bytes()).collect();
    let mut b = b"RIFF".to_vec();
    b.extend_from_slice(&(36 + data.len() as u32).to_le_bytes());
    b.extend_from_slice(b"WAVEfmt ");
    b.extend_from_slice(&16u32.to_le_bytes());
    for v in [3u16, 1] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend_from_slice(&16000u32.to_le_bytes());
    b.extend_from_slice(&64000u32.to_le_bytes());
    for v in [4u16, 32] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend_from_slice(b"data");
    b.extend_from_slice(&(data.len() as u32).to_le_bytes());
    b.extend_from_slice(&data);
    b
}

/// `stylegestures synth [--model MODEL] WAV -o OUT`.
fn synth(model: Option<&Path>, wav: &Path, out: &Path) -> Command {
    let mut c = exe();
    c.arg("synth").arg(wav).arg("-o").arg(out);
    if let Some(m) = model {
        c.arg("--model").arg(m);
    }
    c
}

/// `stylegestures import-torch CKPT --hparams H [--skeleton S] -o OUT`.
fn import(ckpt: &Path, hparams: &Path, skeleton: Option<&Path>, out: &Path) -> Command {
    let mut c = exe();
    c.arg("import-torch")
        .arg(ckpt)
        .arg("--hparams")
        .arg(hparams)
        .arg("-o")
        .arg(out);
    if let Some(s) = skeleton {
        c.arg("--skeleton").arg(s);
    }
    c
}

/// An .npy of f32 with a version-1 header for `shape` (Python tuple text).
fn npy(shape: &str, values: &[f32]) -> Vec<u8> {
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend_from_slice(&(header.len() as u16).to_le_bytes());
    b.extend_from_slice(header.as_bytes());
    for v in values {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

fn cases(dir: &Path) -> Vec<Case> {
    let mut cases = Vec::new();
    let out_bvh = dir.join("out.bvh");
    let out_sgw = dir.join("out.sgw");
    let out_npy = dir.join("out.npy");
    let text = b"this is a text file, not what was asked for\n";
    let fixture = model_dir("small_lstm");
    let (ckpt, hparams) = (fixture.join("state_dict.pth"), fixture.join("config.json"));

    // Weight blobs: `synth --model`.
    let blob = import_fixture("small_lstm", Quant::F32);
    let mut add_blob = |fault, path: PathBuf| {
        cases.push(Case {
            input: "weight blob (`synth --model`)",
            fault,
            command: synth(Some(&path), &speech_wav(), &out_bvh),
            file: path,
            out: out_bvh.clone(),
        })
    };
    add_blob("missing", dir.join("missing.sgw"));
    add_blob("empty", write(&dir.join("empty.sgw"), b""));
    add_blob(
        "truncated",
        write(&dir.join("cut.sgw"), &blob[..blob.len() / 2]),
    );
    add_blob(
        "wrong type",
        write(
            &dir.join("speech.sgw"),
            std::fs::read(speech_wav()).unwrap(),
        ),
    );
    // pose_dim (a one-byte varint after the magic and the version) claims 2^40.
    let mut huge = blob[..5].to_vec();
    huge.extend_from_slice(&[0x80, 0x80, 0x80, 0x80, 0x80, 0x20]);
    huge.extend_from_slice(&blob[6..]);
    fix_crc(&mut huge);
    add_blob("absurd sizes", write(&dir.join("huge.sgw"), &huge));
    let nan = {
        let decoded = stylegestures_weights::Blob::from_bytes(&blob).unwrap();
        let stylegestures_weights::TensorData::F32(mean) = decoded.scalers.pose_mean.data else {
            panic!("an f32 blob has f32 scalers");
        };
        let at = mean.as_ptr() as usize - blob.as_ptr() as usize;
        let mut b = blob.clone();
        b[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        fix_crc(&mut b);
        b
    };
    add_blob("NaN", write(&dir.join("nan.sgw"), &nan));
    // control_dim (the varint after pose_dim) one larger than the tensors are.
    let mut wider = blob.clone();
    wider[6] += 1;
    fix_crc(&mut wider);
    add_blob("wrong shapes", write(&dir.join("wider.sgw"), &wider));

    // WAV: `synth SPEECH.wav`.
    let wav = std::fs::read(speech_wav()).unwrap();
    let mut add_wav = |fault, path: PathBuf| {
        cases.push(Case {
            input: "WAV (`synth`)",
            fault,
            command: synth(None, &path, &out_bvh),
            file: path,
            out: out_bvh.clone(),
        })
    };
    add_wav("missing", dir.join("missing.wav"));
    add_wav("empty", write(&dir.join("empty.wav"), b""));
    add_wav(
        "truncated",
        write(&dir.join("cut.wav"), &wav[..wav.len() / 2]),
    );
    add_wav("wrong type", write(&dir.join("notes.wav"), text));
    let mut one_hz = wav.clone();
    one_hz[24..28].copy_from_slice(&1u32.to_le_bytes()); // sample rate
    one_hz[28..32].copy_from_slice(&2u32.to_le_bytes()); // bytes per second
    add_wav("absurd sizes", write(&dir.join("one_hz.wav"), &one_hz));
    let mut samples = vec![0.1f32; 1600];
    samples[800] = f32::NAN;
    add_wav("NaN", write(&dir.join("nan.wav"), float_wav(&samples)));
    add_wav(
        "wrong shapes",
        write(&dir.join("no_samples.wav"), float_wav(&[])),
    );

    // BVH: `import-torch --skeleton`.
    let bvh =
        std::fs::read_to_string(root().join("assets/genea_upper_body.bvh")).unwrap_or_else(|_| {
            std::fs::read_to_string(fixtures().join("bvh/bvh_anim-0.4.0__test_simple.bvh")).unwrap()
        });
    let mut add_bvh = |fault, path: PathBuf| {
        cases.push(Case {
            input: "BVH (`import-torch --skeleton`)",
            fault,
            command: import(&ckpt, &hparams, Some(&path), &out_sgw),
            file: path,
            out: out_sgw.clone(),
        })
    };
    add_bvh("missing", dir.join("missing.bvh"));
    add_bvh("empty", write(&dir.join("empty.bvh"), b""));
    let motion = bvh.find("MOTION").expect("a MOTION section");
    add_bvh("truncated", write(&dir.join("cut.bvh"), &bvh[..motion / 2]));
    add_bvh("wrong type", write(&dir.join("speech.bvh"), &wav));
    let frames_line = |b: &str, frames: &str| -> String {
        let mut out = String::new();
        for line in b.lines() {
            if line.trim_start().starts_with("Frames:") {
                out.push_str(&format!("Frames: {frames}\n"));
            } else {
                out.push_str(line);
                out.push('\n');
            }
        }
        out
    };
    add_bvh(
        "absurd sizes",
        write(&dir.join("huge.bvh"), frames_line(&bvh, "1099511627776")),
    );
    let nan_bvh = {
        let mut lines: Vec<String> = bvh.lines().map(str::to_string).collect();
        let last = lines.len() - 1;
        let mut vals: Vec<&str> = lines[last].split_whitespace().collect();
        vals[0] = "nan";
        lines[last] = vals.join(" ");
        lines.join("\n") + "\n"
    };
    add_bvh("NaN", write(&dir.join("nan.bvh"), nan_bvh));
    let short_frame = {
        let mut lines: Vec<String> = bvh.lines().map(str::to_string).collect();
        let last = lines.len() - 1;
        let vals: Vec<&str> = lines[last].split_whitespace().collect();
        lines[last] = vals[..vals.len() - 1].join(" ");
        lines.join("\n") + "\n"
    };
    add_bvh("wrong shapes", write(&dir.join("short.bvh"), short_frame));

    // npy: `synth --control-npy C.npy --raw-out OUT.npy`.
    let mut add_npy = |fault, path: PathBuf| {
        let mut c = exe();
        c.arg("synth")
            .arg("--model")
            .arg(dir.join("model.sgw"))
            .arg("--control-npy")
            .arg(&path)
            .arg("--raw-out")
            .arg(&out_npy);
        cases.push(Case {
            input: "npy (`synth --control-npy`)",
            fault,
            command: c,
            file: path,
            out: out_npy.clone(),
        })
    };
    let control = npy("(30, 27)", &vec![0.5; 30 * 27]);
    add_npy("missing", dir.join("missing.npy"));
    add_npy("empty", write(&dir.join("empty.npy"), b""));
    add_npy(
        "truncated",
        write(&dir.join("cut.npy"), &control[..control.len() / 2]),
    );
    add_npy("wrong type", write(&dir.join("notes.npy"), text));
    add_npy(
        "absurd sizes",
        write(
            &dir.join("huge.npy"),
            npy("(1099511627776, 27)", &[0.5; 27]),
        ),
    );
    let mut nan_values = vec![0.5f32; 30 * 27];
    nan_values[100] = f32::NAN;
    add_npy(
        "NaN",
        write(&dir.join("nan.npy"), npy("(30, 27)", &nan_values)),
    );
    add_npy(
        "wrong shapes",
        write(
            &dir.join("narrow.npy"),
            npy("(30, 26)", &vec![0.5; 30 * 26]),
        ),
    );

    // PyTorch checkpoints: `import-torch`.
    let pth = std::fs::read(&ckpt).unwrap();
    let mut add_pth = |fault, path: PathBuf, h: &Path| {
        cases.push(Case {
            input: "PyTorch checkpoint (`import-torch`)",
            fault,
            command: import(&path, h, None, &out_sgw),
            file: path,
            out: out_sgw.clone(),
        })
    };
    add_pth("missing", dir.join("missing.pth"), &hparams);
    add_pth("empty", write(&dir.join("empty.pth"), b""), &hparams);
    add_pth(
        "truncated",
        write(&dir.join("cut.pth"), &pth[..pth.len() / 2]),
        &hparams,
    );
    add_pth("wrong type", write(&dir.join("notes.pth"), text), &hparams);
    let (huge_pth, nan_pth) = torch_variants(&pth);
    add_pth(
        "absurd sizes",
        write(&dir.join("huge.pth"), huge_pth),
        &hparams,
    );
    add_pth("NaN", write(&dir.join("nan.pth"), nan_pth), &hparams);
    add_pth(
        "wrong shapes",
        model_dir("small_gru").join("state_dict.pth"),
        &hparams,
    );

    // hparams JSON: `import-torch --hparams`.
    let json = std::fs::read_to_string(&hparams).unwrap();
    let mut add_json = |fault, path: PathBuf| {
        cases.push(Case {
            input: "hparams JSON (`import-torch --hparams`)",
            fault,
            command: import(&ckpt, &path, None, &out_sgw),
            file: path,
            out: out_sgw.clone(),
        })
    };
    add_json("missing", dir.join("missing.json"));
    add_json("empty", write(&dir.join("empty.json"), b""));
    add_json(
        "truncated",
        write(&dir.join("cut.json"), &json[..json.len() / 2]),
    );
    add_json("wrong type", write(&dir.join("speech.json"), &wav));
    let set = |key: &str, value: &str| -> String {
        let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
        let (section, field) = key.split_once('.').unwrap();
        v["hparams"][section][field] = serde_json::from_str(value).unwrap();
        serde_json::to_string_pretty(&v).unwrap()
    };
    add_json(
        "absurd sizes",
        write(
            &dir.join("huge.json"),
            set("Glow.hidden_channels", "1099511627776"),
        ),
    );
    add_json(
        "NaN",
        write(
            &dir.join("nan.json"),
            set("Data.seqlen", "123456789").replace("123456789", "NaN"),
        ),
    );
    add_json(
        "wrong shapes",
        write(&dir.join("deeper.json"), set("Glow.K", "5")),
    );
    cases
}

/// The fixture checkpoint with its first storage claimed to hold 2^40 floats, and with a
/// NaN in its first storage.
fn torch_variants(pth: &[u8]) -> (Vec<u8>, Vec<u8>) {
    use std::io::{Cursor, Read, Write};
    let mut z = zip::ZipArchive::new(Cursor::new(pth)).unwrap();
    let entries: Vec<(String, Vec<u8>)> = (0..z.len())
        .map(|i| {
            let mut f = z.by_index(i).unwrap();
            let mut b = Vec::new();
            f.read_to_end(&mut b).unwrap();
            (f.name().to_string(), b)
        })
        .collect();
    let rezip = |entries: &[(String, Vec<u8>)]| -> Vec<u8> {
        let mut w = zip::ZipWriter::new(Cursor::new(Vec::new()));
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored);
        for (name, data) in entries {
            w.start_file(name.as_str(), opts).unwrap();
            w.write_all(data).unwrap();
        }
        w.finish().unwrap().into_inner()
    };
    let mut huge = entries.clone();
    let pkl = huge
        .iter_mut()
        .find(|(n, _)| n.ends_with("data.pkl"))
        .unwrap();
    let at = pkl.1.windows(3).position(|w| w == b"cpu").expect("'cpu'") + 3;
    // Skip the memo put after the string, then replace the element count with LONG1 2^40.
    let at = if pkl.1[at] == b'q' { at + 2 } else { at };
    let int_len = match pkl.1[at] {
        b'K' => 2,
        b'M' => 3,
        b'J' => 5,
        op => panic!("opcode {op} after 'cpu'"),
    };
    let mut b = pkl.1[..at].to_vec();
    b.extend_from_slice(b"\x8a\x06");
    b.extend_from_slice(&(1u64 << 40).to_le_bytes()[..6]);
    b.extend_from_slice(&pkl.1[at + int_len..]);
    pkl.1 = b;
    let mut nan = entries.clone();
    let storage = nan
        .iter_mut()
        .find(|(n, _)| n.ends_with("/data/0"))
        .unwrap();
    storage.1[..4].copy_from_slice(&f32::NAN.to_le_bytes());
    (rezip(&huge), rezip(&nan))
}

#[test]
fn every_bad_input_is_one_clear_line_and_leaves_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let dir_path = dir.path().canonicalize().unwrap();
    std::fs::write(
        dir_path.join("model.sgw"),
        import_fixture("small_lstm", Quant::F32),
    )
    .unwrap();
    let mut rows = Vec::new();
    for mut case in cases(&dir_path) {
        let res = case.command.output().unwrap();
        let err = String::from_utf8_lossy(&res.stderr).into_owned();
        let what = format!("{} / {}", case.input, case.fault);
        assert_eq!(res.status.code(), Some(1), "{what}: exit code ({err})");
        assert_eq!(err.trim_end().lines().count(), 1, "{what}: one line: {err}");
        let name = case
            .file
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        assert!(err.contains(&name), "{what}: names {name}: {err}");
        assert!(!case.out.exists(), "{what}: left {}", case.out.display());
        let tmp: Vec<_> = std::fs::read_dir(&dir_path)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect();
        assert!(tmp.is_empty(), "{what}: temporary files {tmp:?}");
        rows.push((
            case.input.to_string(),
            case.fault.to_string(),
            normalise(&err, &dir_path),
        ));
    }
    check_doc_section("host", &table(&rows));
}
