//! Puts memory.x where the linker finds it, and rebuilds when it or the data files change.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").unwrap());
    fs::copy("memory.x", out.join("memory.x")).unwrap();
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    for f in [
        "data/model.sgw",
        "data/control.f32",
        "data/latents.f32",
        "data/pcm.f32",
    ] {
        println!("cargo:rerun-if-changed={f}");
    }
}
