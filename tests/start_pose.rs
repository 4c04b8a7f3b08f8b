//! The start pose (blob format 6): synthesis starts from the pose a blob records, both as the
//! first L output frames and as the past poses the first generated frame is conditioned on;
//! a blob without one starts from the mean pose, and older formats cannot claim one.

mod common;
use common::*;
use stylegestures::flow::export::Quant;
use stylegestures_runtime::{Model, PoseFrame, Synthesizer};
use stylegestures_weights::{Blob, Error, OwnedTensor, PAYLOAD_ALIGN};

/// The small LSTM fixture's blob, and the same model with `start` as its start pose.
fn with_start(start: &[f32]) -> (Vec<u8>, Vec<u8>) {
    let plain = import_fixture("small_lstm", Quant::F32);
    let owned = OwnedTensor::vector(start).unwrap();
    let bytes = {
        let mut blob = Blob::from_bytes(&plain).unwrap();
        blob.start_pose = Some(owned.view());
        blob.to_vec().unwrap()
    };
    (plain, bytes)
}

/// Standardised poses from `frames` control frames (a slow ramp, the same for every model).
fn poses(bytes: &[u8], frames: usize) -> (Vec<Vec<f32>>, Vec<bool>) {
    let model = Model::from_bytes(bytes).unwrap();
    let mut arena = vec![0f32; model.arena_len()];
    let mut synth = Synthesizer::new(&model, &mut arena, 3).unwrap();
    let c = model.sizes().control;
    let (mut out, mut generated) = (Vec::new(), Vec::new());
    let mut sink = |p: PoseFrame<'_>| {
        out.push(p.standardised.to_vec());
        generated.push(p.generated);
    };
    for i in 0..frames {
        let frame = vec![-0.5 + 0.02 * i as f32; c];
        synth.push_control(&frame, &mut sink).unwrap();
    }
    synth.finish(&mut sink).unwrap();
    (out, generated)
}

fn ramp(d: usize) -> Vec<f32> {
    (0..d).map(|i| 0.5 - i as f32 / d as f32).collect()
}

#[test]
fn synthesis_starts_from_the_recorded_pose() {
    let d = Model::from_bytes(&import_fixture("small_lstm", Quant::F32))
        .unwrap()
        .sizes()
        .pose;
    let start = ramp(d);
    let (plain, started) = with_start(&start);
    let (a, gen_a) = poses(&plain, 24);
    let (b, gen_b) = poses(&started, 24);
    assert_eq!(gen_a, gen_b);
    let seqlen = gen_a.iter().take_while(|g| !**g).count();
    assert!(
        seqlen > 0 && seqlen < 24,
        "{seqlen} frames before the first generated one"
    );
    for t in 0..seqlen {
        assert!(
            a[t].iter().all(|v| *v == 0.0),
            "frame {t}: the mean pose without one"
        );
        assert_eq!(b[t], start, "frame {t}: the start pose");
    }
    // The first generated frame is conditioned on the start pose as its past: it differs
    // from the mean-pose model's by far more than rounding (the same weights, seed and input).
    let diff = max_abs_diff(&a[seqlen], &b[seqlen]);
    assert!(diff > 1e-3, "first generated frame moved by only {diff}");
}

#[test]
fn version_6_and_later_store_the_start_pose_aligned_and_older_versions_cannot_claim_one() {
    let d = 45;
    let start = ramp(d);
    let (plain, started) = with_start(&start);
    let back = Blob::from_bytes(&started).unwrap();
    assert_eq!(back.version, stylegestures_weights::FORMAT_VERSION);
    let t = back
        .start_pose
        .as_ref()
        .expect("the start pose survives a round trip");
    assert_eq!((0..d).map(|i| t.get(i).unwrap()).collect::<Vec<_>>(), start);
    let stylegestures_weights::TensorData::F32(bytes) = t.data else {
        panic!("the start pose is f32");
    };
    assert_eq!(
        (bytes.as_ptr() as usize - started.as_ptr() as usize) % PAYLOAD_ALIGN,
        0,
        "aligned like every payload"
    );
    assert_eq!(
        back.to_vec().unwrap(),
        started,
        "decode -> encode is the identity"
    );
    // A blob without one has it as None, and is one byte (the None) longer than format 5.
    let plain_back = Blob::from_bytes(&plain).unwrap();
    assert_eq!(plain_back.start_pose, None);
    let mut v5 = plain_back.clone();
    v5.version = 5;
    let v5 = v5.to_vec().unwrap();
    assert_eq!(v5.len() + 1, plain.len());
    assert_eq!(Blob::from_bytes(&v5).unwrap().start_pose, None);
    // Format 5 has no section for it.
    let mut old = back.clone();
    old.version = 5;
    assert_eq!(
        old.to_vec(),
        Err(Error::BadTensor(
            "a blob before version 6 cannot hold a start pose"
        ))
    );
}

#[test]
fn a_start_pose_of_the_wrong_length_or_not_finite_is_refused() {
    let plain = import_fixture("small_lstm", Quant::F32);
    let blob = Blob::from_bytes(&plain).unwrap();
    let short = OwnedTensor::vector(&[0.0; 44]).unwrap();
    let mut bad = blob.clone();
    bad.start_pose = Some(short.view());
    assert_eq!(
        bad.to_vec(),
        Err(Error::BadTensor("start_pose must be [D]"))
    );
    let mut values = vec![0.0; 45];
    values[7] = f32::NAN;
    let nan = OwnedTensor::vector(&values).unwrap();
    let mut bad = blob.clone();
    bad.start_pose = Some(nan.view());
    assert_eq!(
        bad.to_vec(),
        Err(Error::BadTensor("the start pose holds NaN or infinity"))
    );
}
