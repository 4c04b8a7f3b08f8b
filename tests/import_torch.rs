//! Import of StyleGestures PyTorch checkpoints (zip `torch.save` files) and hparams.
//!
//! Uses only tests/fixtures/stylegestures: the state dicts of small_lstm / small_gru (checked
//! against the key list of their config.json), the tiny trainer checkpoint (checked against
//! graph_tensors.json: shape, float64 sum and first element of every `graph` tensor), plus
//! malformed inputs that must give errors, never panics.

#[path = "common/torch_zip.rs"]
mod torch_zip;
use std::path::{Path, PathBuf};
use torch_zip::{rezip, unzip};

use serde_json::Value as Json;
use stylegestures::import::{
    load_state_dict, load_state_dict_from_bytes, Distribution, Hparams, NetworkModel, StateDict,
};

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/stylegestures")
        .join(rel)
}

fn read_json(rel: &str) -> Json {
    serde_json::from_str(&std::fs::read_to_string(fixture(rel)).unwrap()).unwrap()
}

fn shape_of(v: &Json) -> Vec<usize> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|d| d.as_u64().unwrap() as usize)
        .collect()
}

fn tiny_ckpt_bytes() -> Vec<u8> {
    std::fs::read(fixture("tiny_trainer_ckpt/save_0k1.pkg")).unwrap()
}

/// Deterministic xorshift64* generator for the mutation tests.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Decides, per zip entry (name, bytes), the new bytes or `None` to drop the entry.
type EntryEdit<'a> = &'a dyn Fn(&str, &[u8]) -> Option<Vec<u8>>;

fn check_against_config(sd: &StateDict, config_rel: &str) {
    let cfg = read_json(config_rel);
    let keys = cfg["keys"].as_array().unwrap();
    assert_eq!(sd.len(), keys.len());
    // Same keys, same order, same shapes.
    for ((name, t), want) in sd.iter().zip(keys) {
        assert_eq!(name, want["key"].as_str().unwrap());
        assert_eq!(want["dtype"], "float32");
        assert_eq!(t.shape, shape_of(&want["shape"]), "{name}");
        assert_eq!(t.data.len(), t.numel(), "{name}");
        assert!(
            t.data.iter().all(|x| x.is_finite()),
            "{name} has non-finite values"
        );
    }
    let total: usize = sd.iter().map(|(_, t)| t.numel()).sum();
    assert_eq!(total as u64, cfg["n_state_dict_elements"].as_u64().unwrap());

    let h = Hparams::from_json_value(&cfg).unwrap();
    check_structure(sd, &h);
}

/// Structural facts of a StyleGestures Glow state dict.
fn check_structure(sd: &StateDict, h: &Hparams) {
    let c = 45;
    let gates = match h.network_model {
        NetworkModel::Lstm => 4,
        NetworkModel::Gru => 3,
    };
    let rnn = match h.network_model {
        NetworkModel::Lstm => "lstm",
        NetworkModel::Gru => "gru",
    };
    assert_eq!(sd.len(), 17 * h.k);
    for k in 0..h.k {
        let key = |s: &str| format!("flow.layers.{k}.{s}");
        let p = sd.require(&key("invconv.p")).unwrap();
        assert_eq!(p.shape, vec![c, c]);
        // A permutation matrix: 0/1 entries, one 1 in every row and every column.
        assert!(p.data.iter().all(|&x| x == 0.0 || x == 1.0));
        for i in 0..c {
            let row: f32 = (0..c).map(|j| p.data[i * c + j]).sum();
            let col: f32 = (0..c).map(|j| p.data[j * c + i]).sum();
            assert_eq!((row, col), (1.0, 1.0), "step {k} row/col {i}");
        }
        let sign = sd.require(&key("invconv.sign_s")).unwrap();
        assert_eq!(sign.shape, vec![c]);
        assert!(sign.data.iter().all(|&x| x == 1.0 || x == -1.0));
        assert_eq!(
            sd.require(&key("actnorm.bias")).unwrap().shape,
            vec![1, c, 1]
        );
        let hc = h.hidden_channels;
        let w = sd.require(&key(&format!("f.{rnn}.weight_ih_l0"))).unwrap();
        assert_eq!(w.shape, vec![gates * hc, 22 + 927]);
        let w = sd.require(&key(&format!("f.{rnn}.weight_hh_l1"))).unwrap();
        assert_eq!(w.shape, vec![gates * hc, hc]);
        assert_eq!(
            sd.require(&key("f.linear.weight")).unwrap().shape,
            vec![46, hc]
        );
    }
    assert!(sd.require("flow.layers.99.invconv.p").is_err());
}

#[test]
fn small_lstm_state_dict() {
    let sd = load_state_dict(&fixture("small_lstm/state_dict.pth")).unwrap();
    check_against_config(&sd, "small_lstm/config.json");
}

#[test]
fn small_gru_state_dict() {
    let sd = load_state_dict(&fixture("small_gru/state_dict.pth")).unwrap();
    assert!(sd.contains_key("flow.layers.0.f.gru.weight_ih_l0"));
    check_against_config(&sd, "small_gru/config.json");
}

#[test]
fn tiny_trainer_checkpoint_yields_graph_tensors() {
    let sd = load_state_dict(&fixture("tiny_trainer_ckpt/save_0k1.pkg")).unwrap();
    let want = read_json("tiny_trainer_ckpt/graph_tensors.json");
    let want = want.as_object().unwrap();
    // Exactly the `graph` tensors: nothing from `optim` or anything else.
    let mut got_keys: Vec<&str> = sd.keys().collect();
    let mut want_keys: Vec<&str> = want.keys().map(|k| k.as_str()).collect();
    got_keys.sort_unstable();
    want_keys.sort_unstable();
    assert_eq!(got_keys, want_keys);
    for (name, w) in want {
        let t = sd.get(name).unwrap();
        assert_eq!(t.shape, shape_of(&w["shape"]), "{name}");
        let sum: f64 = t.data.iter().map(|&x| x as f64).sum();
        let want_sum = w["sum"].as_f64().unwrap();
        assert!(
            (sum - want_sum).abs() <= 1e-6 * want_sum.abs() + 1e-9,
            "{name}: sum {sum} vs {want_sum}"
        );
        // `first` is an f32 printed as f64; serde_json's default float parsing may be one f64
        // ulp off, which vanishes when rounding to f32.
        assert_eq!(
            t.data[0],
            w["first"].as_f64().unwrap() as f32,
            "{name}: first element"
        );
    }
    let h = Hparams::from_file(&fixture("tiny_trainer_ckpt/hparams.json")).unwrap();
    assert_eq!((h.k, h.hidden_channels), (2, 16));
    check_structure(&sd, &h);
    // Bytes and file give the same result.
    assert_eq!(load_state_dict_from_bytes(&tiny_ckpt_bytes()).unwrap(), sd);
}

#[test]
fn any_top_folder_name_works() {
    let entries: Vec<_> = unzip(&tiny_ckpt_bytes())
        .into_iter()
        .map(|(n, b)| (n.replacen("save_0k1/", "some other.name/", 1), b))
        .collect();
    let sd = load_state_dict_from_bytes(&rezip(&entries)).unwrap();
    assert_eq!(sd.len(), 34);
}

#[test]
fn hparams_from_fixtures() {
    let lstm = Hparams::from_file(&fixture("small_lstm/config.json")).unwrap();
    assert_eq!(
        (lstm.k, lstm.hidden_channels, lstm.network_model),
        (4, 64, NetworkModel::Lstm)
    );
    assert_eq!(lstm.distribution, Distribution::Normal);
    assert_eq!((lstm.seqlen, lstm.n_lookahead, lstm.framerate), (5, 20, 20));
    assert_eq!(
        (lstm.lr, lstm.betas, lstm.eps),
        (0.0015, (0.9, 0.999), 1e-8)
    );
    assert_eq!((lstm.warmup_steps, lstm.lr_minimum), (3000, 0.00015));
    assert_eq!((lstm.batch_size, lstm.num_batches), (80, 80000));
    assert_eq!((lstm.max_grad_clip, lstm.max_grad_norm), (5.0, 100.0));
    assert_eq!(lstm.dropout, 0.4);
    assert!(lstm.lu_decomposed);

    let gru = Hparams::from_file(&fixture("small_gru/config.json")).unwrap();
    assert_eq!(gru.network_model, NetworkModel::Gru);

    let st = Hparams::from_file(&fixture("small_lstm_studentT/config.json")).unwrap();
    assert_eq!(st.distribution, Distribution::StudentT { df: 50.0 });

    // The bare hparams object (not wrapped in "hparams") also works.
    let cfg = read_json("small_lstm/config.json");
    let bare = Hparams::from_json_str(&cfg["hparams"].to_string()).unwrap();
    assert_eq!(bare, lstm);

    let e = Hparams::from_file(Path::new("/nonexistent/hp.json")).unwrap_err();
    assert!(format!("{e:#}").contains("/nonexistent/hp.json"));
}

#[test]
fn errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad_checkpoint.pth");
    std::fs::write(&p, b"this is not a checkpoint").unwrap();
    let e = format!("{:#}", load_state_dict(&p).unwrap_err());
    assert!(e.contains("bad_checkpoint.pth"), "{e}");
    assert!(e.contains("no zip signature"), "{e}");

    let missing = dir.path().join("missing.pth");
    let e = format!("{:#}", load_state_dict(&missing).unwrap_err());
    assert!(e.contains("missing.pth"), "{e}");
}

#[test]
fn non_zip_and_legacy_inputs() {
    assert!(load_state_dict_from_bytes(b"").is_err());
    assert!(load_state_dict_from_bytes(b"hello world").is_err());
    // The start of a legacy (torch < 1.6) file: protocol-2 pickle of the magic number.
    let legacy = b"\x80\x02\x8a\x0al\xfc\x9cF\xf9 j\xa8P\x19.\x80\x02M\xe9\x03.";
    let e = format!("{:#}", load_state_dict_from_bytes(legacy).unwrap_err());
    assert!(
        e.contains("legacy non-zip torch format; re-save with torch >= 1.6"),
        "{e}"
    );
    // "PK" but not really a zip.
    assert!(load_state_dict_from_bytes(b"PK\x03\x04garbage").is_err());
}

#[test]
fn zip_without_data_pkl() {
    let entries: Vec<_> = unzip(&tiny_ckpt_bytes())
        .into_iter()
        .filter(|(n, _)| !n.ends_with("data.pkl"))
        .collect();
    let e = format!(
        "{:#}",
        load_state_dict_from_bytes(&rezip(&entries)).unwrap_err()
    );
    assert!(e.contains("no data.pkl"), "{e}");
    let e = format!("{:#}", load_state_dict_from_bytes(&rezip(&[])).unwrap_err());
    assert!(e.contains("no data.pkl"), "{e}");
}

#[test]
fn bad_storages_and_byteorder() {
    let base = unzip(&tiny_ckpt_bytes());
    let edit = |f: EntryEdit| -> String {
        let entries: Vec<_> = base
            .iter()
            .filter_map(|(n, b)| f(n, b).map(|nb| (n.clone(), nb)))
            .collect();
        format!(
            "{:#}",
            load_state_dict_from_bytes(&rezip(&entries)).unwrap_err()
        )
    };
    // A storage entry that is too short.
    let e = edit(&|n, b| {
        Some(if n == "save_0k1/data/0" {
            b[..b.len() - 4].to_vec()
        } else {
            b.to_vec()
        })
    });
    assert!(e.contains("expected 180"), "{e}");
    // ... too long.
    let e = edit(&|n, b| {
        Some(if n == "save_0k1/data/0" {
            [b, &[0u8; 4]].concat()
        } else {
            b.to_vec()
        })
    });
    assert!(e.contains("data/0"), "{e}");
    // A missing storage entry.
    let e = edit(&|n, b| (n != "save_0k1/data/3").then(|| b.to_vec()));
    assert!(e.contains("data/3"), "{e}");
    // Big-endian files are refused.
    let e = edit(&|n, b| {
        Some(if n.ends_with("/byteorder") {
            b"big".to_vec()
        } else {
            b.to_vec()
        })
    });
    assert!(e.contains("little-endian"), "{e}");
    // Without a byteorder entry (older zip files) the file still loads.
    let entries: Vec<_> = base
        .iter()
        .filter(|(n, _)| !n.ends_with("/byteorder"))
        .cloned()
        .collect();
    assert_eq!(
        load_state_dict_from_bytes(&rezip(&entries)).unwrap().len(),
        34
    );
}

#[test]
fn truncated_files_are_errors() {
    for rel in ["tiny_trainer_ckpt/save_0k1.pkg", "small_gru/state_dict.pth"] {
        let bytes = std::fs::read(fixture(rel)).unwrap();
        let n = bytes.len();
        let mut cuts: Vec<usize> = (0..64).map(|i| i * n / 64).collect();
        cuts.extend([1, 2, 3, 4, 21, 22, 30, n - 22, n - 21, n - 1]);
        for cut in cuts {
            assert!(
                load_state_dict_from_bytes(&bytes[..cut]).is_err(),
                "{rel} cut at {cut}"
            );
        }
    }
}

#[test]
fn truncated_pickles_are_errors() {
    let base = unzip(&tiny_ckpt_bytes());
    let pkl = &base
        .iter()
        .find(|(n, _)| n.ends_with("data.pkl"))
        .unwrap()
        .1;
    for cut in (0..pkl.len()).step_by(97).chain([pkl.len() - 1]) {
        let entries: Vec<_> = base
            .iter()
            .map(|(n, b)| {
                (
                    n.clone(),
                    if n.ends_with("data.pkl") {
                        pkl[..cut].to_vec()
                    } else {
                        b.clone()
                    },
                )
            })
            .collect();
        assert!(
            load_state_dict_from_bytes(&rezip(&entries)).is_err(),
            "pickle cut at {cut}"
        );
    }
}

#[test]
fn mutated_pickles_never_panic() {
    let base = unzip(&tiny_ckpt_bytes());
    let pkl = base
        .iter()
        .find(|(n, _)| n.ends_with("data.pkl"))
        .unwrap()
        .1
        .clone();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut errors = 0;
    let rounds = 400;
    for round in 0..rounds {
        let mut m = pkl.clone();
        for _ in 0..1 + rng.below(4) {
            let i = rng.below(m.len());
            match rng.below(3) {
                0 => m[i] = rng.next() as u8,
                1 => m[i] ^= 1 << rng.below(8),
                // An opcode-ish byte, to reach more paths of the reader.
                _ => {
                    m[i] = b"()tsuqhjrXKMJNQRb.\x80\x85\x86\x87\x88\x89\x8a\x8c\x94\x95\xff"
                        [rng.below(29)]
                }
            }
        }
        let entries: Vec<_> = base
            .iter()
            .map(|(n, b)| {
                (
                    n.clone(),
                    if n.ends_with("data.pkl") {
                        m.clone()
                    } else {
                        b.clone()
                    },
                )
            })
            .collect();
        match load_state_dict_from_bytes(&rezip(&entries)) {
            Err(e) => {
                errors += 1;
                assert!(!format!("{e:#}").is_empty(), "round {round}");
            }
            // A mutation inside, say, the optimizer state or a string can be harmless.
            Ok(sd) => assert!(sd.len() <= 34, "round {round}"),
        }
    }
    assert!(
        errors > rounds / 4,
        "only {errors} of {rounds} mutations were errors"
    );
}

#[test]
fn mutated_archives_never_panic() {
    let bytes = tiny_ckpt_bytes();
    let mut rng = Rng(12345);
    for _ in 0..300 {
        let mut m = bytes.clone();
        for _ in 0..1 + rng.below(8) {
            // Aim at the headers (start and central directory at the end) half of the time.
            let i = match rng.below(3) {
                0 => rng.below(200.min(m.len())),
                1 => m.len() - 1 - rng.below(6000.min(m.len())),
                _ => rng.below(m.len()),
            };
            m[i] = rng.next() as u8;
        }
        let _ = load_state_dict_from_bytes(&m);
    }
}
