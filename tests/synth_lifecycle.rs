//! The synthesizer's life cycle: a stream takes control frames or PCM, `finish` ends it once,
//! nothing is taken after it until `reset`, and input refused as a whole changes nothing.

use stylegestures::flow::synthesis::DEFAULT_MODEL;
use stylegestures_runtime::{Error, Model, PoseFrame, Synthesizer};

/// Standardised poses from pushing `frames` control frames of `value`, then finishing.
fn control_run(synth: &mut Synthesizer<'_, '_>, frames: usize, value: f32) -> Vec<f32> {
    let c = 27;
    let mut out = Vec::new();
    for i in 0..frames {
        let frame = vec![value + 0.01 * i as f32; c];
        synth
            .push_control(&frame, &mut |p: PoseFrame<'_>| {
                out.extend_from_slice(p.standardised)
            })
            .unwrap();
    }
    synth
        .finish(&mut |p: PoseFrame<'_>| out.extend_from_slice(p.standardised))
        .unwrap();
    out
}

#[test]
fn finish_ends_the_stream_once_and_reset_starts_over() {
    let model = Model::from_bytes(DEFAULT_MODEL).unwrap();
    let mut arena = vec![0f32; model.arena_len()];
    let mut synth = Synthesizer::new(&model, &mut arena, 4).unwrap();
    let first = control_run(&mut synth, 30, 0.2);
    assert_eq!(
        first.len(),
        30 * model.sizes().pose,
        "one pose per frame after finish"
    );

    // A second finish pads nothing more.
    let mut more = 0;
    synth.finish(&mut |_p: PoseFrame<'_>| more += 1).unwrap();
    assert_eq!(more, 0);
    // Nothing is taken after finish.
    let frame = vec![0.1f32; 27];
    let after = synth.push_control(&frame, &mut |_p: PoseFrame<'_>| {});
    assert_eq!(
        after,
        Err(Error::BadConfig("push after finish: call reset first"))
    );
    assert_eq!(
        synth.push_pcm(&[0.0; 100], &mut |_p: PoseFrame<'_>| {}),
        Err(Error::BadConfig("push after finish: call reset first"))
    );
    // reset: the same input gives the same poses again.
    synth.reset();
    assert_eq!(control_run(&mut synth, 30, 0.2), first);
}

#[test]
fn one_stream_takes_control_frames_or_pcm_not_both() {
    let model = Model::from_bytes(DEFAULT_MODEL).unwrap();
    let mut arena = vec![0f32; model.arena_len()];
    let mut synth = Synthesizer::new(&model, &mut arena, 4).unwrap();
    let mixed = Err(Error::BadConfig(
        "a stream takes control frames or PCM, not both: call reset to switch",
    ));
    synth
        .push_control(&[0.0; 27], &mut |_p: PoseFrame<'_>| {})
        .unwrap();
    assert_eq!(
        synth.push_pcm(&[0.0; 100], &mut |_p: PoseFrame<'_>| {}),
        mixed
    );
    synth.reset();
    synth
        .push_pcm(&[0.0; 100], &mut |_p: PoseFrame<'_>| {})
        .unwrap();
    assert_eq!(
        synth.push_control(&[0.0; 27], &mut |_p: PoseFrame<'_>| {}),
        mixed
    );
}

#[test]
fn input_refused_as_a_whole_changes_nothing() {
    let model = Model::from_bytes(DEFAULT_MODEL).unwrap();
    let mut arena = vec![0f32; model.arena_len()];
    let mut synth = Synthesizer::new(&model, &mut arena, 4).unwrap();
    let clean = control_run(&mut synth, 20, -0.3);
    synth.reset();
    let mut out = Vec::new();
    for i in 0..20 {
        // A short frame and a NaN frame before each good one: both refused, nothing moves.
        assert!(matches!(
            synth.push_control(&[0.0; 26], &mut |_p: PoseFrame<'_>| {}),
            Err(Error::WrongLength {
                expected: 27,
                got: 26
            })
        ));
        assert_eq!(
            synth.push_control(&[f32::NAN; 27], &mut |_p: PoseFrame<'_>| {}),
            Err(Error::NonFinite)
        );
        let frame = vec![-0.3 + 0.01 * i as f32; 27];
        synth
            .push_control(&frame, &mut |p: PoseFrame<'_>| {
                out.extend_from_slice(p.standardised)
            })
            .unwrap();
    }
    synth
        .finish(&mut |p: PoseFrame<'_>| out.extend_from_slice(p.standardised))
        .unwrap();
    assert_eq!(out, clean);
    // PCM the front end refuses (NaN, or beyond 1e6) is refused whole too.
    synth.reset();
    assert_eq!(
        synth.push_pcm(&[0.0, f32::NAN], &mut |_p: PoseFrame<'_>| {}),
        Err(Error::NonFinite)
    );
    assert!(synth.push_pcm(&[2e6], &mut |_p: PoseFrame<'_>| {}).is_err());
    synth
        .push_pcm(&[0.01; 1600], &mut |_p: PoseFrame<'_>| {})
        .expect("the stream goes on after refused samples");
}
