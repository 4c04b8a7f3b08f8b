//! The streaming log-mel front end fed arbitrary PCM (NaN, infinities, huge values, any
//! length and chunking): each push is an error or finite frames, never a panic. The front end
//! is reused across inputs through `reset`, so the fuzzer also checks that a reset one
//! behaves.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::cell::RefCell;
use stylegestures::audio::features::stylegestures_mel_config;
use stylegestures_runtime::frontend::MelFrontend;
use stylegestures_weights::PadMode;

thread_local! {
    /// One front end per pad mode, made once (its tables cost more than a short input's
    /// frames) and `reset` before each input, which must make it as good as new.
    static FRONT_ENDS: [RefCell<MelFrontend<'static>>; 2] =
        [PadMode::Constant, PadMode::Reflect].map(|pad| {
            let cfg = stylegestures_mel_config(16000, pad).unwrap();
            let arena = vec![0f32; MelFrontend::arena_len(&cfg).unwrap()].leak();
            RefCell::new(MelFrontend::new(cfg, arena).unwrap())
        });
}

fuzz_target!(|data: &[u8]| {
    let Some((&head, body)) = data.split_first() else {
        return;
    };
    let pad = (head & 1) as usize;
    let chunk = 1 + (head as usize >> 1) * 13;
    let samples: Vec<f32> = body
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    FRONT_ENDS.with(|fes| {
        let mut fe = fes[pad].borrow_mut();
        fe.reset();
        let mut check = |frame: &[f32]| assert!(frame.iter().all(|v| v.is_finite()), "{frame:?}");
        for part in samples.chunks(chunk) {
            if fe.push(part, &mut check).is_err() {
                return;
            }
        }
        let _ = fe.finish(&mut check);
    });
});
