//! The training model against the reference: fixture A's NLL per sequence, and the exact
//! round trip FlowParams -> burn modules -> FlowParams.

use std::path::PathBuf;

use stylegestures::flow::params::FlowParams;
use stylegestures::import::load_state_dict;
use stylegestures::import::state_dict::{flow_from_state_dict, TorchLayout};
use stylegestures::io::npy::read_npz;
use stylegestures_train::train::{model::TrainFlow, nll_of_params, run::device};
use stylegestures_weights::{CellType, Prior};

fn dir(name: &str) -> PathBuf {
    // The workspace root: the fixtures are shared with the host crate's tests.
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .join("tests/fixtures/stylegestures")
        .join(name)
}

fn fixture_params(weights: &str, cell: CellType, prior: Prior) -> FlowParams {
    let sd = load_state_dict(&dir(weights).join("state_dict.pth")).expect("state dict");
    let get = |k: &str| sd.get(k).map(|t| (t.shape.clone(), &t.data[..]));
    flow_from_state_dict(
        &get,
        TorchLayout {
            cell,
            prior,
            seqlen: 5,
            lookahead: 20,
        },
    )
    .expect("flow")
}

fn check_fixture_a(fixture: &str, weights: &str, cell: CellType, prior: Prior) {
    let p = fixture_params(weights, cell, prior);
    let fx = read_npz(&dir(fixture).join("fixture_a_forward.npz")).expect("npz");
    let (x, cond, nll_ref) = (&fx["x"], &fx["cond"], &fx["nll"]);
    let (b, t) = (x.shape[0], x.shape[2]);
    let nll = nll_of_params(&p, &x.data, &cond.data, b, t);
    let mut worst = 0f64;
    for (i, (&got, &want)) in nll.iter().zip(&nll_ref.data).enumerate() {
        let rel = (got - want as f64).abs() / (want as f64).abs();
        println!("{fixture} item {i}: nll {got:.6} reference {want:.6} rel err {rel:.2e}");
        worst = worst.max(rel);
    }
    println!("{fixture}: worst relative error {worst:.3e}");
    assert!(worst <= 1e-4, "{fixture}: relative error {worst:e}");
}

#[test]
fn fixture_a_small_lstm() {
    check_fixture_a("small_lstm", "small_lstm", CellType::Lstm, Prior::Normal);
}

#[test]
fn fixture_a_small_gru() {
    check_fixture_a("small_gru", "small_gru", CellType::Gru, Prior::Normal);
}

#[test]
fn fixture_a_small_lstm_student_t() {
    check_fixture_a(
        "small_lstm_studentT",
        "small_lstm",
        CellType::Lstm,
        Prior::StudentT { df: 50.0 },
    );
}

#[test]
fn params_round_trip_is_identity() {
    for (w, cell) in [("small_lstm", CellType::Lstm), ("small_gru", CellType::Gru)] {
        let p = fixture_params(w, cell, Prior::Normal);
        let back = TrainFlow::from_params(&p, &device()).to_params();
        assert!(back == p, "{w}: to_params(from_params(p)) != p");
        // Also through the autodiff device.
        let back = TrainFlow::from_params(&p, &device().autodiff()).to_params();
        assert!(back == p, "{w}: autodiff round trip differs");
    }
}

#[test]
fn exp_coupling_scale_agrees_with_the_blob_oracle() {
    // The extension's scale exp(b tanh(h / b)): the burn model's likelihood equals the host's
    // f64 forward direction on the exported blob (budget 1e-4, as for the reference's), and
    // the parameters survive the round trip through the burn modules.
    let mut p = fixture_params("small_lstm", CellType::Lstm, Prior::Normal);
    p.coupling = stylegestures_weights::CouplingScale::Exp { bound: 2.0 };
    let back = TrainFlow::from_params(&p, &device()).to_params();
    assert!(
        back == p,
        "to_params(from_params(p)) != p with the exp scale"
    );
    let fx = read_npz(&dir("small_lstm").join("fixture_a_forward.npz")).expect("npz");
    let (x, cond) = (&fx["x"], &fx["cond"]);
    let (b, t) = (x.shape[0], x.shape[2]);
    let ours = nll_of_params(&p, &x.data, &cond.data, b, t);
    let meta = stylegestures::flow::export::BlobMeta::stylegestures_default(
        16000,
        stylegestures_weights::PadMode::Reflect,
        45,
        27,
    );
    let blob =
        stylegestures::flow::export::build_blob(&p, &meta, stylegestures::flow::export::Quant::F32)
            .unwrap();
    let m = stylegestures::flow::synthesis::model(&blob).unwrap();
    let oracle = stylegestures::flow::likelihood::nll(&m, &x.data, &cond.data, b, t).unwrap();
    let sigmoid = nll_of_params(
        &fixture_params("small_lstm", CellType::Lstm, Prior::Normal),
        &x.data,
        &cond.data,
        b,
        t,
    );
    for ((o, r), s) in ours.iter().zip(&oracle).zip(&sigmoid) {
        assert!(((o - r) / r).abs() <= 1e-4, "burn {o} vs oracle {r}");
        assert!(
            (o - s).abs() > 1e-3,
            "the scale made no difference ({o} vs {s})"
        );
    }
}
