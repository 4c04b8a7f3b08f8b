//! The bundled style model (models/style-height.sgw) follows its style control on speech it
//! never saw (examples/speech.wav, CMU ARCTIC): synthesised at the 15%, 50% and 85% quantiles
//! of its training values, the generated right hand is higher at each step up, and the step
//! from 15% to 85% is at least half the training data's own (see docs/training.md, "The style
//! model").

use std::path::Path;
use stylegestures::flow::style_response::style_response;
use stylegestures::flow::synthesis::model;

fn check_follows(file: &str, what: &str) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let bytes = std::fs::read(root.join(file)).unwrap();
    let m = model(&bytes).unwrap();
    let results = style_response(
        &m,
        &[root.join("examples/speech.wav")],
        &[0, 1, 2],
        m.default_temperature(),
    )
    .unwrap();
    assert_eq!(results.len(), 3);
    for r in &results {
        eprintln!(
            "{file} seed {}: {what} at 15/50/85%: {:.3} {:.3} {:.3} (training {:.3} {:.3} {:.3}), response {:.2}",
            r.seed, r.generated[0], r.generated[1], r.generated[2], r.training[0], r.training[1], r.training[2], r.response
        );
        assert!(
            r.ordered,
            "{file} seed {}: 15% < 50% < 85% in the motion",
            r.seed
        );
        assert!(
            r.response >= 0.5,
            "{file} seed {}: the motion moves {:.2} of the data's 15-85% spread (want >= 0.5)",
            r.seed,
            r.response
        );
    }
}

#[test]
fn the_hands_follow_the_height_control_on_unseen_speech() {
    check_follows("models/style-height.sgw", "hand height");
}
