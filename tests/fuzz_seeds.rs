//! The blob loader's fuzz seeds (fuzz/seeds/weights_loader/) are tiny valid models of
//! today's blob format, one per weight type, cell and prior: made here, so they cannot fall
//! behind a format change (with `STYLEGESTURES_BLESS=1` this test rewrites them), and each
//! loads and synthesises from control and from PCM, as the fuzz target drives them.

use std::path::PathBuf;
use stylegestures::flow::export::{build_blob, BlobMeta, Quant, SkeletonMeta};
use stylegestures::flow::params::{FlowParams, RnnParams, StepParams};
use stylegestures_runtime::{Model, PoseFrame, Synthesizer};
use stylegestures_weights::{CellType, CouplingScale, PadMode, Prior};

/// Pose `pose_dim`, the 27 mel bands, one past pose, no look-ahead, one flow step of hidden 2.
fn tiny_flow(cell: CellType, prior: Prior, coupling: CouplingScale, pose_dim: usize) -> FlowParams {
    let (control_dim, seqlen, lookahead, hidden) = (27, 1, 0, 2);
    let mut v = 0u32;
    let mut values = |n: usize, scale: f32| -> Vec<f32> {
        (0..n)
            .map(|_| {
                v = v.wrapping_mul(1_103_515_245).wrapping_add(12_345);
                ((v >> 16) % 201) as f32 / 100.0 * scale - scale
            })
            .collect()
    };
    let cond = seqlen * pose_dim + (seqlen + 1 + lookahead) * control_dim;
    let gates = hidden * if cell == CellType::Lstm { 4 } else { 3 };
    let layer = |input: usize, values: &mut dyn FnMut(usize, f32) -> Vec<f32>| RnnParams {
        w_ih: values(gates * input, 0.3),
        w_hh: values(gates * hidden, 0.3),
        b_ih: values(gates, 0.1),
        b_hh: values(gates, 0.1),
    };
    let layers = vec![layer(pose_dim / 2 + cond, &mut values)];
    let step = StepParams {
        actnorm_bias: values(pose_dim, 0.1),
        actnorm_logs: values(pose_dim, 0.1),
        perm: (0..pose_dim).rev().collect(),
        sign_s: (0..pose_dim)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect(),
        log_s: values(pose_dim, 0.1),
        l: values(pose_dim * pose_dim, 0.1),
        u: values(pose_dim * pose_dim, 0.1),
        layers,
        out_w: values(2 * (pose_dim - pose_dim / 2) * hidden, 0.1),
        out_b: values(2 * (pose_dim - pose_dim / 2), 0.1),
    };
    FlowParams {
        pose_dim,
        control_dim,
        seqlen,
        lookahead,
        hidden,
        cell,
        prior,
        coupling,
        steps: vec![step],
    }
}

fn seeds() -> Vec<(&'static str, Vec<u8>)> {
    let kinds = [
        (
            "tiny_lstm_f32.sgw",
            CellType::Lstm,
            Prior::Normal,
            CouplingScale::Sigmoid,
            Quant::F32,
        ),
        (
            "tiny_gru_studentt_f16.sgw",
            CellType::Gru,
            Prior::StudentT { df: 5.0 },
            CouplingScale::Sigmoid,
            Quant::F16,
        ),
        (
            "tiny_lstm_exp_int8.sgw",
            CellType::Lstm,
            Prior::Normal,
            CouplingScale::Exp { bound: 3.0 },
            Quant::Int8,
        ),
    ];
    let mut out: Vec<(&'static str, Vec<u8>)> = kinds
        .into_iter()
        .map(|(name, cell, prior, coupling, quant)| {
            let flow = tiny_flow(cell, prior, coupling, 2);
            let mut meta = BlobMeta::stylegestures_default(16000, PadMode::Constant, 2, 27);
            meta.notes = "fuzz seed (tests/fuzz_seeds.rs)".into();
            (name, build_blob(&flow, &meta, quant).unwrap())
        })
        .collect();
    // A full-body model: one joint (the root) and the root's six travel features (blob
    // format 4's root motion), with its skeleton and a start pose.
    let flow = tiny_flow(CellType::Lstm, Prior::Normal, CouplingScale::Sigmoid, 9);
    let mut meta = BlobMeta::stylegestures_default(16000, PadMode::Constant, 9, 27);
    meta.notes = "fuzz seed (tests/fuzz_seeds.rs)".into();
    meta.skeleton = Some(SkeletonMeta {
        hierarchy: "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition \
                    Zposition Zrotation Xrotation Yrotation\n\tEnd Site\n\t{\n\t\tOFFSET 0 10 \
                    0\n\t}\n}\n"
            .into(),
        frame_time: 0.05,
        constant_frame: vec![0.0, 90.0, 0.0, 0.0, 0.0, 0.0],
        pose_joints: vec!["Hips".into()],
    });
    meta.root = Some(stylegestures_weights::RootMotion {
        joint: 0,
        offset: 3,
        velocity: 6,
    });
    // And a start pose (format 6's section), so the fuzzer mutates one.
    meta.start_pose = Some((0..9).map(|i| 0.1 * i as f32 - 0.4).collect());
    out.push((
        "tiny_full_body_int8.sgw",
        build_blob(&flow, &meta, Quant::Int8).unwrap(),
    ));
    out
}

fn seed_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fuzz/seeds/weights_loader")
}

#[test]
fn weights_loader_seeds_are_todays_tiny_models() {
    let bless = std::env::var_os("STYLEGESTURES_BLESS").is_some();
    for (name, bytes) in seeds() {
        let path = seed_dir().join(name);
        if bless {
            std::fs::create_dir_all(seed_dir()).unwrap();
            std::fs::write(&path, &bytes).unwrap();
        }
        let committed = std::fs::read(&path).unwrap_or_default();
        assert!(
            committed == bytes,
            "{} differs from the blob this test makes ({} bytes against {}): rerun with \
             STYLEGESTURES_BLESS=1 if the blob format changed on purpose",
            path.display(),
            committed.len(),
            bytes.len()
        );
        assert!(bytes.len() < 16_000, "{name}: {} bytes", bytes.len());
    }
}

#[test]
fn each_seed_loads_and_synthesises_from_control_and_pcm() {
    for (name, bytes) in seeds() {
        let model = Model::from_bytes(&bytes).unwrap();
        let mut arena = vec![0f32; model.arena_len()];
        let mut synth = Synthesizer::new(&model, &mut arena, 1).unwrap();
        let mut generated = 0;
        let mut sink = |p: PoseFrame<'_>| {
            assert!(p.features.iter().all(|v| v.is_finite()), "{name}");
            generated += p.generated as usize;
        };
        for _ in 0..6 {
            synth.push_control(&[0.5; 27], &mut sink).unwrap();
        }
        synth.reset();
        synth.push_pcm(&[0.1; 4000], &mut sink).unwrap();
        synth.finish(&mut sink).unwrap();
        assert!(generated >= 8, "{name}: {generated} frames generated");
    }
}
