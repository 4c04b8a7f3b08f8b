//! Any text through the BVH parser (and the hierarchy-only parser): an error or a motion
//! whose every frame has one value per channel, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use stylegestures::motion::bvh::Bvh;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(bvh) = Bvh::parse(text) {
        for i in 0..bvh.frames() {
            let _ = bvh.frame(i);
        }
        // What the parser accepts, the writer writes and the parser reads back.
        let dir = std::env::temp_dir().join(format!("sg-fuzz-bvh-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&dir);
        let path = dir.join("m.bvh");
        if bvh.write_file(&path).is_ok() {
            let again = Bvh::from_file(&path).expect("a written BVH reads back");
            assert_eq!(again.frames(), bvh.frames());
        }
    }
    let _ = Bvh::parse_hierarchy(text);
});
