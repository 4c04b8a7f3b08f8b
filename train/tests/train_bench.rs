//! Training throughput (ignored by default; `cargo test --release --test train_bench --
//! --ignored --nocapture`). Reference PyTorch (1 thread): 1.07-1.20 s per step for K 4,
//! H 64, batch 80, T 95.

use stylegestures_train::train::{bench_train_steps, TrainConfig};

#[test]
fn bench_runs() {
    let cfg = TrainConfig {
        k: 2,
        hidden: 8,
        ..Default::default()
    };
    let t = bench_train_steps(&cfg, 2, 6, 2).unwrap();
    assert_eq!(t.len(), 2);
    assert!(t.iter().all(|&s| s > 0.0));
}

#[test]
#[ignore]
fn bench_small_k4_h64() {
    let cfg = TrainConfig {
        k: 4,
        hidden: 64,
        ..Default::default()
    };
    let t = bench_train_steps(&cfg, 80, 95, 5).unwrap();
    let mut s = t.clone();
    s.sort_by(f64::total_cmp);
    println!(
        "K 4 H 64 batch 80 T 95: s/step {:?}, median {:.3} s ({:.2} steps/s)",
        t,
        s[s.len() / 2],
        1.0 / s[s.len() / 2]
    );
}
