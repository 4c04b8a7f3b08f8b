//! Any byte string through the .npy reader: an error or an array whose data fill its shape.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(a) = stylegestures::io::npy::parse_npy(data) {
        let n = a.shape.iter().try_fold(1usize, |n, &d| n.checked_mul(d));
        assert_eq!(n, Some(a.data.len()), "shape {:?}", a.shape);
    }
});
