//! Forward conformance (fixture A): the likelihood of a blob imported from the reference
//! checkpoints matches the PyTorch nll per sequence.

mod common;
use common::*;
use stylegestures::flow::export::Quant;
use stylegestures::flow::likelihood::nll;
use stylegestures::flow::synthesis::model;

#[test]
fn blob_nll_matches_reference() {
    for (name, weights) in [
        ("small_lstm", "small_lstm"),
        ("small_gru", "small_gru"),
        ("small_lstm_studentT", "small_lstm"),
    ] {
        let mut blob = import_fixture(weights, Quant::F32);
        if name.ends_with("studentT") {
            // same weights, Student-t prior: re-import with that config's hparams
            blob = import_with_hparams(weights, &model_dir(name).join("config.json"));
        }
        let m = model(&blob).unwrap();
        let fx = npz(name, "fixture_a_forward.npz");
        let (x, cond, reference) = (&fx["x"], &fx["cond"], &fx["nll"]);
        let ours = nll(&m, &x.data, &cond.data, x.shape[0], x.shape[2]).unwrap();
        for (b, (o, r)) in ours.iter().zip(&reference.data).enumerate() {
            let rel = ((o - *r as f64) / *r as f64).abs();
            eprintln!("{name} seq {b}: ours {o:.6} reference {r:.6} rel {rel:.2e}");
            assert!(rel <= 1e-4, "{name} seq {b}: {o} vs {r}");
        }
    }
}
