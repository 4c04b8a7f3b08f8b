//! Reverse conformance with the original PyTorch StyleGestures (fixture B), through the
//! no_std runtime API directly: import -> blob -> Synthesizer, frame by frame.

mod common;
use common::*;
use stylegestures::flow::export::Quant;
use stylegestures::flow::synthesis::{model, synth_control};
use stylegestures_runtime::{Model, Synthesizer};

/// Runs both batch items of a fixture-B file; returns (max abs error, reference std).
fn reverse_error(name: &str, file: &str, quant: Quant) -> (f32, f32) {
    let blob = import_fixture(name, quant);
    let m = model(&blob).unwrap();
    let fx = npz(name, file);
    let mut worst = 0f32;
    let mut all_ref = Vec::new();
    for b in 0..2 {
        let control = control_item(&fx, b);
        let z = z_item(&fx, b);
        let poses = synth_control(&m, &control, Some(&z), 0, 1.0).unwrap();
        let s = m.sizes();
        assert_eq!(poses.frames(), control.shape[0] - s.lookahead, "N - F rows");
        let (head, generated) = poses.standardised.split_at(s.seqlen * s.pose);
        assert!(
            head.iter().all(|&v| v == 0.0),
            "first L frames are the mean pose"
        );
        let reference = sampled_item(&fx, b);
        worst = worst.max(max_abs_diff(generated, &reference));
        all_ref.extend(reference);
    }
    (worst, std_dev(&all_ref))
}

#[test]
fn f32_reverse_matches_reference_lstm_and_gru() {
    for name in ["small_lstm", "small_gru"] {
        for file in ["fixture_b_reverse.npz", "fixture_b_reverse_temp0.7.npz"] {
            let (err, sd) = reverse_error(name, file, Quant::F32);
            eprintln!("{name} {file} f32: max abs error {err:.3e} (reference std {sd:.3})");
            assert!(err <= 1e-4, "{name} {file}: {err}");
        }
    }
}

#[test]
fn f16_and_int8_stay_within_budget() {
    for name in ["small_lstm", "small_gru"] {
        let (e16, sd) = reverse_error(name, "fixture_b_reverse.npz", Quant::F16);
        let (e8, _) = reverse_error(name, "fixture_b_reverse.npz", Quant::Int8);
        eprintln!(
            "{name}: f16 max abs error {e16:.4} ({:.3}% of std {sd:.3}), int8 {e8:.4} ({:.3}%)",
            100.0 * e16 / sd,
            100.0 * e8 / sd
        );
        assert!(e16 <= 0.01 * sd, "{name} f16: {e16} > 1% of {sd}");
        assert!(e8 <= 0.05 * sd, "{name} int8: {e8} > 5% of {sd}");
    }
}

#[test]
fn hidden_state_after_first_frame_matches_reference() {
    // The RNN states are internal; instead check the first generated frame bit-closely and
    // that running the same input twice after reset() gives identical output.
    let blob = import_fixture("small_lstm", Quant::F32);
    let m = Model::from_bytes(&blob).unwrap();
    let fx = npz("small_lstm", "fixture_b_reverse.npz");
    let control = control_item(&fx, 0);
    let z = z_item(&fx, 0);
    let mut arena = vec![0f32; m.arena_len()];
    let mut synth = Synthesizer::new(&m, &mut arena, 0).unwrap();
    let run = |synth: &mut Synthesizer<'_, '_>| {
        let mut out = Vec::new();
        let mut used = 0;
        for i in 0..control.shape[0] {
            let latent = &z.data[used * 45..(used + 1) * 45];
            if synth.next_consumes_latent() {
                used += 1;
            }
            synth
                .push_control_with_latent(control.row(i), latent, &mut |p| {
                    out.extend_from_slice(p.standardised)
                })
                .unwrap();
        }
        out
    };
    let first = run(&mut synth);
    synth.reset();
    let second = run(&mut synth);
    assert_eq!(first, second, "reset() restores the initial state");
    let reference = sampled_item(&fx, 0);
    assert!(max_abs_diff(&first[5 * 45..6 * 45], &reference[..45]) < 2e-5);
}

#[test]
fn arena_too_small_and_wrong_lengths_are_errors() {
    let blob = import_fixture("small_gru", Quant::Int8);
    let m = Model::from_bytes(&blob).unwrap();
    let mut small = vec![0f32; m.arena_len() - 1];
    assert!(matches!(
        Synthesizer::new(&m, &mut small, 0),
        Err(stylegestures_runtime::Error::ArenaTooSmall { .. })
    ));
    let mut arena = vec![0f32; m.arena_len()];
    let mut synth = Synthesizer::new(&m, &mut arena, 0).unwrap();
    let mut sink = |_p: stylegestures_runtime::PoseFrame<'_>| {};
    assert!(synth.push_control(&[0.0; 26], &mut sink).is_err());
    assert!(synth.push_control(&[f32::NAN; 27], &mut sink).is_err());
    assert!(synth.set_temperature(-1.0).is_err());
    assert!(synth.push_control(&[0.0; 27], &mut sink).is_ok());
}

/// An original-code style model (C = 28: 27 mel bands, then the style value; the shape of
/// the reference's MG-H/V/R runs, made with its Glow class, see the fixture README): import
/// finds the style channel, and synthesis matches the reference with either style value, so
/// the style reaches the coupling nets in the reference's column. The two style values move
/// the reference poses by up to 0.14, far outside the f32 budget.
#[test]
fn an_original_style_model_imports_and_matches_the_reference() {
    let blob = import_fixture("style_lstm", Quant::F32);
    let m = model(&blob).unwrap();
    let s = m.sizes();
    assert_eq!(s.control, 28, "27 mel bands and the style value");
    let style = m.style().expect("a style channel");
    assert_eq!(style.kind, stylegestures_weights::StyleKind::Unknown);
    let fx = npz("style_lstm", "fixture_b_reverse.npz");
    for (control, sampled) in [
        ("control", "sampled"),
        ("control_style_swapped", "sampled_style_swapped"),
    ] {
        for b in 0..2 {
            let control = control_item_of(&fx, control, b);
            let poses = synth_control(&m, &control, Some(&z_item(&fx, b)), 0, 1.0).unwrap();
            let generated = &poses.standardised[s.seqlen * s.pose..];
            let err = max_abs_diff(generated, &sampled_item_of(&fx, sampled, b));
            eprintln!("style_lstm {sampled} item {b}: f32 max abs error {err:.3e}");
            assert!(err <= 1e-4, "{sampled} item {b}: {err}");
        }
    }
}
