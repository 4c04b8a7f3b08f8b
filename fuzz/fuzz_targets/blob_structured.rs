//! Structure-aware: arbitrary dimensions and weights make a self-consistent flow, which is
//! exported (f32, f16 or int8), loaded, and run for a few frames from control and from PCM.
//! Each step is an `Err` or finite poses, never a panic.
#![no_main]

use libfuzzer_sys::arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;
use stylegestures::flow::export::{build_blob, BlobMeta, Quant};
use stylegestures::flow::params::{FlowParams, RnnParams, StepParams};
use stylegestures_runtime::{Model, PoseFrame, Synthesizer};
use stylegestures_weights::{CellType, CouplingScale, PadMode, Prior};

/// `n` values: mostly small, with the fuzzer's own floats (huge, tiny, NaN) mixed in.
fn values(u: &mut Unstructured<'_>, n: usize, scale: f32) -> Result<Vec<f32>> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let v = if u.is_empty() {
            ((i * 37 % 23) as f32 - 11.0) / 11.0
        } else if u.ratio(1, 16)? {
            f32::from_bits(u.arbitrary()?)
        } else {
            (u.int_in_range(-1000i16..=1000)? as f32) / 1000.0
        };
        out.push(v * scale);
    }
    Ok(out)
}

fn flow(u: &mut Unstructured<'_>) -> Result<(FlowParams, Quant)> {
    let pose_dim = u.int_in_range(2..=12usize)?;
    let control_dim = u.int_in_range(1..=8usize)?;
    let seqlen = u.int_in_range(1..=4usize)?;
    let lookahead = u.int_in_range(0..=4usize)?;
    let hidden = u.int_in_range(1..=16usize)?;
    let k = u.int_in_range(1..=3usize)?;
    let layers = u.int_in_range(1..=2usize)?;
    let cell = if u.arbitrary()? {
        CellType::Gru
    } else {
        CellType::Lstm
    };
    let prior = if u.arbitrary()? {
        Prior::StudentT {
            df: u.int_in_range(1..=50u8)? as f32,
        }
    } else {
        Prior::Normal
    };
    let quant = [Quant::F32, Quant::F16, Quant::Int8][u.int_in_range(0..=2usize)?];
    let coupling = if u.arbitrary()? {
        CouplingScale::Exp {
            bound: u.int_in_range(1..=10u8)? as f32 * 0.5,
        }
    } else {
        CouplingScale::Sigmoid
    };
    let scale = [1.0f32, 0.1, 10.0, 1e4][u.int_in_range(0..=3usize)?];
    let (z1, z2) = (pose_dim / 2, pose_dim - pose_dim / 2);
    let cond = seqlen * pose_dim + (seqlen + 1 + lookahead) * control_dim;
    let gates = hidden * if cell == CellType::Lstm { 4 } else { 3 };
    let mut steps = Vec::new();
    for _ in 0..k {
        let mut rnn = Vec::new();
        for l in 0..layers {
            let input = if l == 0 { z1 + cond } else { hidden };
            rnn.push(RnnParams {
                w_ih: values(u, gates * input, scale)?,
                w_hh: values(u, gates * hidden, scale)?,
                b_ih: values(u, gates, scale)?,
                b_hh: values(u, gates, scale)?,
            });
        }
        let mut perm: Vec<usize> = (0..pose_dim).collect();
        for i in (1..pose_dim).rev() {
            perm.swap(i, u.int_in_range(0..=i)?);
        }
        steps.push(StepParams {
            actnorm_bias: values(u, pose_dim, 1.0)?,
            actnorm_logs: values(u, pose_dim, 1.0)?,
            perm,
            sign_s: (0..pose_dim)
                .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
                .collect(),
            log_s: values(u, pose_dim, 1.0)?,
            l: values(u, pose_dim * pose_dim, 0.3)?,
            u: values(u, pose_dim * pose_dim, 0.3)?,
            layers: rnn,
            out_w: values(u, 2 * z2 * hidden, scale)?,
            out_b: values(u, 2 * z2, scale)?,
        });
    }
    Ok((
        FlowParams {
            pose_dim,
            control_dim,
            seqlen,
            lookahead,
            hidden,
            cell,
            prior,
            coupling,
            steps,
        },
        quant,
    ))
}

fuzz_target!(|data: &[u8]| {
    let mut u = Unstructured::new(data);
    let Ok((flow, quant)) = flow(&mut u) else {
        return;
    };
    let meta =
        BlobMeta::stylegestures_default(16000, PadMode::Constant, flow.pose_dim, flow.control_dim);
    let Ok(blob) = build_blob(&flow, &meta, quant) else {
        return;
    };
    let model = Model::from_bytes(&blob).expect("what export writes, the loader reads");
    let mut arena = vec![0f32; model.arena_len()];
    let mut synth = Synthesizer::new(&model, &mut arena, 1).expect("an arena of arena_len");
    let check = |p: PoseFrame<'_>| {
        assert!(
            p.standardised.iter().all(|v| v.is_finite()),
            "{:?}",
            p.standardised
        );
        assert!(p.features.iter().all(|v| v.is_finite()));
    };
    let c = model.sizes().control;
    let frame: Vec<f32> = (0..c).map(|i| (i as f32 * 0.7).sin() * 2.0).collect();
    for _ in 0..12 {
        if synth.push_control(&frame, &mut { check }).is_err() {
            break;
        }
    }
    synth.reset();
    let pcm: Vec<f32> = (0..4000).map(|i| (i as f32 * 0.03).sin() * 0.5).collect();
    if synth.push_pcm(&pcm, &mut { check }).is_ok() {
        let _ = synth.finish(&mut { check });
    }
});
