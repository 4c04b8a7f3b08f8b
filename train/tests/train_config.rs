//! Training config (TOML / hparams JSON), the Noam schedule and the checkpoint file.

use std::path::PathBuf;

use stylegestures_train::train::{
    optim::{noam_lr, scheduled_lr},
    Cell, PriorKind, TrainConfig, TrainDevice,
};
use stylegestures_train::training::{run_training, TrainOptions};

fn dir(name: &str) -> PathBuf {
    // The workspace root: the fixtures are shared with the host crate's tests.
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .join("tests/fixtures/stylegestures")
        .join(name)
}

#[test]
fn defaults_are_the_genea_entry() {
    let c = TrainConfig::default();
    assert_eq!(
        (c.k, c.hidden, c.cell, c.prior),
        (16, 512, Cell::Lstm, PriorKind::Normal)
    );
    assert_eq!((c.batch_size, c.steps, c.warmup), (80, 80_000, 3000));
    assert_eq!(
        (c.lr, c.lr_floor, c.clip_value, c.clip_norm),
        (1.5e-3, 1.5e-4, 5.0, 100.0)
    );
    assert_eq!(
        (c.seqlen, c.lookahead, c.pose_dropout, c.df),
        (5, 20, 0.4, 50.0)
    );
    assert_eq!(c.cond_dim(45, 27), 927);
    assert_eq!(c.effective_clip_value(), Some(5.0));
}

#[test]
fn toml_round_trip_and_partial_files() {
    let c = TrainConfig {
        k: 4,
        hidden: 64,
        cell: Cell::Gru,
        seed: 3,
        ..Default::default()
    };
    let s = c.to_toml_string();
    assert_eq!(TrainConfig::from_toml_str(&s).unwrap(), c);
    let p = TrainConfig::from_toml_str("k = 2\nprior = \"studentt\"\ndf = 7.0\n").unwrap();
    assert_eq!(
        (p.k, p.prior, p.df, p.hidden),
        (2, PriorKind::StudentT, 7.0, 512)
    );
    assert_eq!(p.effective_clip_value(), None);
    assert_eq!(p.effective_clip_norm(), None);
    let e = TrainConfig::from_toml_str("hiden = 3\n").unwrap_err();
    assert!(format!("{e:#}").contains("hiden"), "{e:#}");
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("t.toml");
    std::fs::write(&f, "k = 3\nclip_norm = -1.0\n").unwrap();
    let c = TrainConfig::from_file(&f).unwrap();
    assert_eq!(
        (c.k, c.effective_clip_norm(), c.effective_clip_value()),
        (3, None, Some(5.0))
    );
}

#[test]
fn control_gain_and_device_keys() {
    let c = TrainConfig::from_toml_str("control_gain = 0.3\ndevice = \"cpu\"\n").unwrap();
    assert_eq!((c.control_gain, c.device), (0.3, TrainDevice::Cpu));
    assert_eq!(TrainConfig::default().control_gain, 1.0);
    let e = TrainConfig::from_toml_str("control_gain = 0.0\n").unwrap_err();
    assert!(format!("{e:#}").contains("control_gain"), "{e:#}");
    let gpu = TrainConfig::from_toml_str("device = \"wgpu\"\n");
    if cfg!(feature = "wgpu") {
        assert_eq!(gpu.unwrap().device, TrainDevice::Wgpu);
    } else {
        let e = gpu.unwrap_err();
        assert!(format!("{e:#}").contains("--features wgpu"), "{e:#}");
    }
    assert!(TrainConfig::from_toml_str("device = \"tpu\"\n").is_err());
}

#[test]
fn hparams_json() {
    let c = TrainConfig::from_file(&dir("small_lstm_studentT").join("config.json")).unwrap();
    assert_eq!(
        (c.k, c.hidden, c.cell, c.prior, c.df),
        (4, 64, Cell::Lstm, PriorKind::StudentT, 50.0)
    );
    assert_eq!(
        (c.batch_size, c.steps, c.warmup, c.lr, c.lr_floor),
        (80, 80_000, 3000, 1.5e-3, 1.5e-4)
    );
    assert_eq!((c.seqlen, c.lookahead, c.pose_dropout), (5, 20, 0.4));
    assert_eq!(
        (c.log_every, c.val_every, c.checkpoint_every, c.sample_every),
        (50, 500, 40_000, 40_000)
    );
    assert_eq!(c.effective_clip_value(), None);
    let g = TrainConfig::from_file(&dir("small_gru").join("config.json")).unwrap();
    assert_eq!((g.cell, g.prior), (Cell::Gru, PriorKind::Normal));
}

#[test]
fn noam_schedule() {
    let (peak, w, floor) = (1.5e-3, 3000, 1.5e-4);
    // Linear warm-up to the peak at step w.
    assert!((noam_lr(peak, w, floor, 0) - peak / 3000.0).abs() < 1e-15);
    assert!((noam_lr(peak, w, floor, 2999) - peak).abs() < 1e-12);
    // Then s^-0.5 decay, floored.
    let s = 12_000.0f64;
    assert!((noam_lr(peak, w, floor, 11_999) - peak * (3000.0 / s).sqrt()).abs() < 1e-12);
    assert_eq!(noam_lr(peak, w, floor, 500_000), floor);
}

#[test]
fn annealing_falls_from_the_noam_rate_to_zero_over_the_last_steps() {
    let cfg =
        TrainConfig::from_toml_str("lr = 3e-3\nwarmup = 100\nsteps = 4000\nlr_anneal = 1000\n")
            .unwrap();
    let noam = |s| noam_lr(cfg.lr, cfg.warmup, cfg.lr_floor, s);
    // Untouched before the last 1000 steps, and at the first of them.
    for s in [0, 99, 1000, 2999, 3000] {
        assert_eq!(scheduled_lr(&cfg, s), noam(s), "step {s}");
    }
    // Half way: half the Noam rate (cos(pi / 2) = 0, to rounding).
    assert!((scheduled_lr(&cfg, 3500) - 0.5 * noam(3500)).abs() < 1e-15);
    // Falling every step, below the floor at the end, and the last step's rate tiny.
    let mut last = scheduled_lr(&cfg, 3000);
    for s in 3001..4000 {
        let lr = scheduled_lr(&cfg, s);
        assert!(lr < last, "step {s}: {lr} after {last}");
        last = lr;
    }
    assert!(last < 1e-5 * noam(3999) + 1e-12 && last > 0.0, "{last}");
    assert!(scheduled_lr(&cfg, 3900) < cfg.lr_floor);
    // Off: the Noam schedule throughout.
    let off = TrainConfig {
        lr_anneal: 0,
        ..cfg.clone()
    };
    for s in [0, 3500, 3999] {
        assert_eq!(scheduled_lr(&off, s), noam(s));
    }
}

#[test]
fn reverse_invconv_init_starts_each_map_as_the_reversed_order() {
    use stylegestures_runtime::rng::Pcg32;
    use stylegestures_train::train::init::init_params;
    let cfg =
        TrainConfig::from_toml_str("k = 3\nhidden = 8\ninvconv_init = \"reverse\"\n").unwrap();
    let p = init_params(&cfg, 7, 4, &mut Pcg32::new(1));
    for st in &p.steps {
        assert_eq!(st.perm, vec![6, 5, 4, 3, 2, 1, 0]);
        assert!(st.l.iter().chain(&st.u).chain(&st.log_s).all(|&v| v == 0.0));
        assert!(st.sign_s.iter().all(|&v| v == 1.0));
    }
    // The default is the reference's random rotation: mixing from the start.
    let random = TrainConfig {
        invconv_init: Default::default(),
        ..cfg
    };
    let p = init_params(&random, 7, 4, &mut Pcg32::new(1));
    assert!(p.steps.iter().all(|st| st.l.iter().any(|&v| v != 0.0)));
    let e = TrainConfig::from_toml_str("invconv_init = \"identity\"\n").unwrap_err();
    assert!(format!("{e:#}").contains("`reverse`"), "{e:#}");
}

/// The error of `run_training` with `cfg` and `--steps steps` on a data folder that does not
/// exist; asserts that no run folder was made (the refusal came before the data were read).
fn refused_before_the_data(cfg: &TrainConfig, steps: u64) -> String {
    let opts = TrainOptions {
        steps: Some(steps),
        ..Default::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let e = run_training(
        &dir.path().join("no-data"),
        &dir.path().join("run"),
        cfg,
        &opts,
    )
    .unwrap_err();
    assert!(!dir.path().join("run").exists());
    format!("{e:#}")
}

#[test]
fn an_anneal_longer_than_the_run_is_refused() {
    let cfg = TrainConfig::from_toml_str("lr_anneal = 1000\nsteps = 5000\n").unwrap();
    let e = refused_before_the_data(&cfg, 500);
    assert!(e.contains("lr_anneal is 1000"), "{e}");
}

#[test]
fn control_fed_only_after_the_run_is_refused() {
    let cfg = TrainConfig::from_toml_str("control_from_step = 2500\nsteps = 5000\n").unwrap();
    assert_eq!(cfg.control_from_step, 2500);
    assert_eq!(TrainConfig::default().control_from_step, 0);
    let e = refused_before_the_data(&cfg, 2500);
    assert!(
        e.contains("control_from_step is 2500 but the run has 2500 steps"),
        "{e}"
    );
}

#[test]
fn seqlen_zero_is_refused() {
    let e = TrainConfig::from_toml_str("seqlen = 0\n").unwrap_err();
    assert!(format!("{e:#}").contains("seqlen"), "{e:#}");
}
