//! The streaming log-mel front end fed arbitrary PCM (NaN, infinities, huge values, any
//! length and chunking): each push is an error or finite frames, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use stylegestures::audio::features::stylegestures_mel_config;
use stylegestures_runtime::frontend::MelFrontend;
use stylegestures_weights::PadMode;

fuzz_target!(|data: &[u8]| {
    let Some((&head, body)) = data.split_first() else {
        return;
    };
    let pad = if head & 1 == 0 {
        PadMode::Constant
    } else {
        PadMode::Reflect
    };
    let chunk = 1 + (head as usize >> 1) * 13;
    let cfg = stylegestures_mel_config(16000, pad).unwrap();
    let mut arena = vec![0f32; MelFrontend::arena_len(&cfg).unwrap()];
    let mut fe = MelFrontend::new(cfg, &mut arena).unwrap();
    let samples: Vec<f32> = body
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let mut check = |frame: &[f32]| assert!(frame.iter().all(|v| v.is_finite()), "{frame:?}");
    for part in samples.chunks(chunk) {
        if fe.push(part, &mut check).is_err() {
            return;
        }
    }
    let _ = fe.finish(&mut check);
});
