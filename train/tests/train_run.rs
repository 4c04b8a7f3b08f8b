//! The training loop: exact resume, refusal to clobber a run, the checkpoint round trip and
//! a learning sanity check.

use std::path::Path;

use stylegestures_runtime::rng::Pcg32;
use stylegestures_train::train::checkpoint::Checkpoint;
use stylegestures_train::train::{
    load_run_params, train, zero_control_window, BatchSource, RandomSource, TrainBatch, TrainConfig,
};

fn tiny_cfg() -> TrainConfig {
    TrainConfig {
        k: 2,
        hidden: 16,
        seqlen: 2,
        lookahead: 2,
        batch_size: 4,
        window: 10,
        steps: 12,
        lr: 1e-2,
        warmup: 5,
        lr_floor: 1e-3,
        checkpoint_every: 6,
        val_every: 4,
        log_every: 1,
        sample_every: 0,
        progress: false,
        seed: 11,
        // Draws from the same generator as the batches: resume must carry them too.
        pose_noise: 0.5,
        pose_offset_noise: 0.3,
        control_noise: 0.2,
        ..TrainConfig::default()
    }
}

fn source(cfg: &TrainConfig) -> RandomSource {
    RandomSource {
        pose_dim: 6,
        control_dim: 3,
        cond_dim: cfg.cond_dim(6, 3),
        frames: cfg.window,
    }
}

fn logged_losses(dir: &Path) -> Vec<(u64, f64)> {
    let text = std::fs::read_to_string(dir.join("log.jsonl")).unwrap();
    text.lines()
        .filter_map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            Some((v.get("step")?.as_u64()?, v.get("loss")?.as_f64()?))
        })
        .collect()
}

#[test]
fn validation_is_masked_and_leaves_training_alone() {
    let cfg = tiny_cfg();
    assert!(cfg.pose_dropout > 0.0);
    let tmp = tempfile::tempdir().unwrap();
    let fresh_run = |cfg: &TrainConfig, name: &str| {
        train(
            &source(cfg),
            cfg,
            &tmp.path().join(name),
            false,
            &mut |_, _| Ok(()),
        )
        .unwrap()
    };
    let with_val = fresh_run(&cfg, "v");
    let mut quiet = cfg.clone();
    quiet.val_every = 0;
    let without = fresh_run(&quiet, "q");
    // Validating (and drawing its masks) must not change a single training step.
    assert_eq!(with_val.losses, without.losses);
    assert!(without.validations.is_empty());
    // Masked and clean curves are both there, at the same steps, and differ once training
    // has started (at step 0 the couplings' zero-initialised output layers ignore the
    // conditioning, so the two coincide).
    let steps = |v: &[(u64, f64)]| v.iter().map(|p| p.0).collect::<Vec<_>>();
    assert_eq!(
        steps(&with_val.validations),
        steps(&with_val.validations_clean)
    );
    for (m, c) in with_val.validations.iter().zip(&with_val.validations_clean) {
        assert!(m.1.is_finite() && c.1.is_finite());
        if m.0 == 0 {
            assert_eq!(m.1, c.1);
        } else {
            assert!(
                (m.1 - c.1).abs() > 1e-6 * c.1.abs(),
                "masked {m:?} = clean {c:?}"
            );
        }
    }
    // Without dropout in training there is nothing to mask: the two coincide.
    let mut no_drop = cfg.clone();
    no_drop.pose_dropout = 0.0;
    let nd = fresh_run(&no_drop, "n");
    assert_eq!(nd.validations, nd.validations_clean);
}

/// The thread count changes no bit: burn flex splits its products by output blocks, each
/// summed in the same order, and the losses, validations and checkpoints are those of one
/// thread. Sized so that the first layer's input products (1000 rows x 256 gate columns x
/// 30 inputs) exceed flex's threshold for running them in parallel (192^3 multiply-adds).
#[test]
fn threads_change_no_bit() {
    let mut cfg = tiny_cfg();
    cfg.hidden = 64;
    cfg.batch_size = 10;
    cfg.window = 100;
    cfg.steps = 4;
    cfg.checkpoint_every = 2;
    cfg.val_every = 2;
    let src = source(&cfg);
    let tmp = tempfile::tempdir().unwrap();
    let run = |threads: usize, name: &str| {
        let mut c = cfg.clone();
        c.threads = threads;
        let s = train(&src, &c, &tmp.path().join(name), false, &mut |_, _| Ok(())).unwrap();
        let bytes = std::fs::read(tmp.path().join(name).join("checkpoint.sgtrain")).unwrap();
        (
            s.losses,
            s.validations,
            Checkpoint::from_bytes(&bytes).unwrap(),
        )
    };
    let one = run(1, "one");
    let two = run(2, "two");
    assert_eq!(one.0.len(), 4);
    assert_eq!(one.0, two.0, "losses");
    assert_eq!(one.1, two.1, "validations");
    let (a, b) = (&one.2, &two.2);
    assert_eq!((a.step, a.rng), (b.step, b.rng));
    assert!(a.params == b.params, "parameters differ");
    assert_eq!((a.config.threads, b.config.threads), (1, 2));
    // The optimiser records name parameters by burn's per-run ids, so their bytes differ
    // between any two runs; that the states are the same shows in what follows them: both
    // runs resumed on one thread for two more steps give the same losses.
    let mut longer = cfg.clone();
    longer.steps = 6;
    let resume = |name: &str| {
        train(&src, &longer, &tmp.path().join(name), true, &mut |_, _| {
            Ok(())
        })
        .unwrap()
        .losses
    };
    let (after_one, after_two) = (resume("one"), resume("two"));
    assert_eq!(after_one.len(), 2);
    assert_eq!(after_one, after_two, "resumed from the 2-thread run");
}

/// Batch chunks run at the same time on two threads give the bits they give on one (each
/// part on its own copy of the model, summed in part order); and they compute the same loss
/// as the whole batch, up to f32 rounding.
#[test]
fn batch_chunks_change_no_bit_across_threads() {
    let mut cfg = tiny_cfg();
    cfg.batch_size = 5;
    cfg.steps = 3;
    cfg.checkpoint_every = 3;
    cfg.val_every = 0;
    let src = source(&cfg);
    let tmp = tempfile::tempdir().unwrap();
    let run = |threads: usize, chunks: usize, name: &str| {
        let mut c = cfg.clone();
        c.threads = threads;
        c.batch_chunks = chunks;
        let s = train(&src, &c, &tmp.path().join(name), false, &mut |_, _| Ok(())).unwrap();
        let bytes = std::fs::read(tmp.path().join(name).join("checkpoint.sgtrain")).unwrap();
        (s.losses, Checkpoint::from_bytes(&bytes).unwrap().params)
    };
    let whole = run(1, 1, "whole");
    let one = run(1, 2, "one");
    let two = run(2, 2, "two");
    assert_eq!(one.0.len(), 3);
    assert_eq!(one.0, two.0, "losses");
    assert!(one.1 == two.1, "parameters differ");
    // The first step starts from the same parameters: the loss of 3 + 2 items, each part's
    // mean scaled by its share, against the mean of all 5. Both sum a few thousand f32
    // terms, so they may differ by the rounding of such sums; 1e-4 relative is that bound.
    let (a, b) = (whole.0[0].1, one.0[0].1);
    assert!((a - b).abs() <= 1e-4 * a.abs(), "whole {a}, chunked {b}");
    // Not trivially equal: the parts are real (different rounding shows after a step or two,
    // or at least the same loss comes from two separate passes); a wrong scaling would be
    // off by a factor of 2 or more.
    assert!(whole
        .0
        .iter()
        .zip(&one.0)
        .all(|(w, c)| (w.1 - c.1).abs() <= 1e-2 * w.1.abs()));
}

#[test]
fn resume_is_exact() {
    let cfg = tiny_cfg();
    let src = source(&cfg);
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));

    let full = train(&src, &cfg, &a, false, &mut |_, _| Ok(())).unwrap();
    assert_eq!(full.final_step, 12);
    assert_eq!(full.losses.len(), 12);
    // steps 0 (after the ActNorm initialisation), 4, 8 and 12
    assert_eq!(full.validations.len(), 4);
    assert_eq!(full.validations[0].0, 0);

    // Same run, killed at step 8 (after the step-6 checkpoint) by the sample callback.
    let mut killing = cfg.clone();
    killing.sample_every = 8;
    let err = train(&src, &killing, &b, false, &mut |_, step| {
        anyhow::bail!("killed at {step}")
    })
    .unwrap_err();
    assert!(format!("{err:#}").contains("killed at 8"));
    let resumed = train(&src, &cfg, &b, true, &mut |_, _| Ok(())).unwrap();
    assert_eq!(resumed.start_step, 6);
    assert_eq!(resumed.final_step, 12);
    assert_eq!(
        resumed.losses,
        full.losses[6..].to_vec(),
        "resumed losses differ"
    );
    assert_eq!(resumed.validations, full.validations[2..].to_vec());
    assert_eq!(
        resumed.validations_clean,
        full.validations_clean[2..].to_vec()
    );
    // The log of the resumed run has every step once, with the uninterrupted run's losses.
    assert_eq!(logged_losses(&b), logged_losses(&a));
    // (serde_json's default float parsing is not bit-exact in the last digit.)
    let logged = logged_losses(&a);
    assert_eq!(logged.len(), full.losses.len());
    for (l, f) in logged.iter().zip(&full.losses) {
        assert!(
            l.0 == f.0 && (l.1 - f.1).abs() <= 1e-12 * f.1.abs(),
            "{l:?} vs {f:?}"
        );
    }

    // Same final parameters.
    let (pa, ca) = load_run_params(&a).unwrap();
    let (pb, _) = load_run_params(&b).unwrap();
    assert!(pa == pb, "final parameters differ");
    assert_eq!(ca, cfg);
    println!("losses: {:?}", full.losses);
}

#[test]
fn refuses_to_clobber_a_run() {
    let mut cfg = tiny_cfg();
    cfg.steps = 2;
    cfg.val_every = 0;
    let src = source(&cfg);
    let tmp = tempfile::tempdir().unwrap();
    train(&src, &cfg, tmp.path(), false, &mut |_, _| Ok(())).unwrap();
    let err = train(&src, &cfg, tmp.path(), false, &mut |_, _| Ok(())).unwrap_err();
    assert!(
        format!("{err:#}").contains("already holds a training checkpoint"),
        "{err:#}"
    );
    // Resuming a finished run does nothing; overwrite starts afresh.
    let r = train(&src, &cfg, tmp.path(), true, &mut |_, _| Ok(())).unwrap();
    assert!(r.losses.is_empty());
    cfg.overwrite = true;
    let r = train(&src, &cfg, tmp.path(), false, &mut |_, _| Ok(())).unwrap();
    assert_eq!(r.losses.len(), 2);
    // A different model is refused on resume.
    cfg.hidden = 8;
    cfg.steps = 4;
    let err = train(&src, &cfg, tmp.path(), true, &mut |_, _| Ok(())).unwrap_err();
    assert!(format!("{err:#}").contains("another model"), "{err:#}");
}

/// Poses that are a fixed linear function of the current control frame plus a little noise.
struct Learnable {
    cfg: TrainConfig,
}

impl Learnable {
    fn make(&self, rng: &mut Pcg32, batch: usize) -> TrainBatch {
        let (d, c, t) = (6usize, 3usize, self.cfg.window);
        let cond_dim = self.cfg.cond_dim(d, c);
        let mut spare = None;
        let mut cond: Vec<f32> = (0..batch * cond_dim * t)
            .map(|_| rng.normal(&mut spare))
            .collect();
        let mut x = vec![0f32; batch * d * t];
        // The current frame's control is window slot `seqlen`.
        let cur = self.cfg.seqlen * d + self.cfg.seqlen * c;
        for bi in 0..batch {
            for f in 0..t {
                for ch in 0..d {
                    let ctl = cond[(bi * cond_dim + cur + ch % c) * t + f];
                    x[(bi * d + ch) * t + f] =
                        (1.0 + ch as f32) * ctl + 0.05 * rng.normal(&mut spare) + ch as f32;
                }
            }
        }
        // No past poses in this toy problem.
        for bi in 0..batch {
            for ch in 0..self.cfg.seqlen * d {
                for f in 0..t {
                    cond[(bi * cond_dim + ch) * t + f] = 0.0;
                }
            }
        }
        TrainBatch {
            batch,
            frames: t,
            pose_dim: d,
            cond_dim,
            x,
            cond,
        }
    }
}

impl BatchSource for Learnable {
    fn pose_dim(&self) -> usize {
        6
    }
    fn control_dim(&self) -> usize {
        3
    }
    fn train_batch(&self, rng: &mut Pcg32, batch: usize) -> TrainBatch {
        self.make(rng, batch)
    }
    fn validation_batches(&self, batch: usize) -> Vec<TrainBatch> {
        vec![self.make(&mut Pcg32::new(99), batch)]
    }
    fn pose_step_std(&self) -> Vec<f32> {
        vec![1.0; 6]
    }
}

#[test]
fn loss_drops_on_learnable_data() {
    let cfg = TrainConfig {
        k: 3,
        hidden: 16,
        steps: 150,
        batch_size: 8,
        window: 12,
        lr: 1e-2,
        warmup: 20,
        lr_floor: 1e-3,
        checkpoint_every: 0,
        val_every: 150,
        pose_dropout: 0.0,
        ..tiny_cfg()
    };
    let src = Learnable { cfg: cfg.clone() };
    let tmp = tempfile::tempdir().unwrap();
    let s = train(&src, &cfg, tmp.path(), false, &mut |_, _| Ok(())).unwrap();
    let first: f64 = s.losses[..5].iter().map(|l| l.1).sum::<f64>() / 5.0;
    let last: f64 = s.losses[s.losses.len() - 5..]
        .iter()
        .map(|l| l.1)
        .sum::<f64>()
        / 5.0;
    println!(
        "loss first 5 steps {first:.3}, last 5 {last:.3}, validation {:?}, {:.1} steps/s",
        s.validations, s.steps_per_s
    );
    assert!(last < first - 5.0, "loss did not drop: {first} -> {last}");
}

/// A source as a `--zero-control` run sees it: the control window zeroed, no speech channels
/// (so no draws for the control's augmentations).
struct ZeroedControl<S>(S);

impl<S: BatchSource> BatchSource for ZeroedControl<S> {
    fn pose_dim(&self) -> usize {
        self.0.pose_dim()
    }
    fn control_dim(&self) -> usize {
        self.0.control_dim()
    }
    fn speech_channels(&self) -> usize {
        0
    }
    fn train_batch(&self, rng: &mut Pcg32, batch: usize) -> TrainBatch {
        let mut b = self.0.train_batch(rng, batch);
        zero_control_window(&mut b, 2);
        b
    }
    fn validation_batches(&self, batch: usize) -> Vec<TrainBatch> {
        let mut v = self.0.validation_batches(batch);
        v.iter_mut().for_each(|b| zero_control_window(b, 2));
        v
    }
    fn pose_step_std(&self) -> Vec<f32> {
        self.0.pose_step_std()
    }
}

#[test]
fn control_from_step_is_the_zeroed_twin_until_then() {
    let cfg = TrainConfig {
        // Draws for the speech's augmentation after the switch, none before it.
        control_noise: 0.2,
        steps: 36,
        // The twin's step-12 checkpoint is resumed below.
        keep_checkpoints: 10,
        ..tiny_cfg()
    };
    assert_eq!(cfg.seqlen, 2, "ZeroedControl assumes seqlen 2");
    let learnable = || Learnable { cfg: cfg.clone() };
    let mut late = cfg.clone();
    late.control_from_step = 12;
    let tmp = tempfile::tempdir().unwrap();
    let (twin_dir, late_dir, resumed_dir) = (
        tmp.path().join("twin"),
        tmp.path().join("late"),
        tmp.path().join("resumed"),
    );
    let twin = train(
        &ZeroedControl(learnable()),
        &cfg,
        &twin_dir,
        false,
        &mut |_, _| Ok(()),
    )
    .unwrap();
    let fed = train(&learnable(), &late, &late_dir, false, &mut |_, _| Ok(())).unwrap();
    // Bit for bit the twin up to the switch, validations included (the control's weights are
    // zero, so the validation's real control changes nothing).
    assert_eq!(fed.losses[..12], twin.losses[..12]);
    assert_eq!(fed.validations[..4], twin.validations[..4]);
    // Then the speech is fed: these data's poses follow it, which the twin cannot know.
    assert_ne!(fed.losses[12..], twin.losses[12..]);
    for (f, t) in fed.validations[4..].iter().zip(&twin.validations[4..]) {
        assert!(
            f.1 < t.1,
            "validation nll at step {}: {:.3} fed, {:.3} zeroed",
            f.0,
            f.1,
            t.1
        );
    }

    // The twin's step-12 checkpoint resumed with the control fed continues exactly as the run
    // above: its (untrained, random) control weights are zeroed at the switch.
    std::fs::create_dir_all(&resumed_dir).unwrap();
    std::fs::copy(
        twin_dir.join("checkpoints/step_0000012.sgtrain"),
        resumed_dir.join("checkpoint.sgtrain"),
    )
    .unwrap();
    let resumed = train(&learnable(), &late, &resumed_dir, true, &mut |_, _| Ok(())).unwrap();
    assert_eq!(resumed.start_step, 12);
    assert_eq!(resumed.losses, fed.losses[12..].to_vec());
    let (pa, _) = load_run_params(&late_dir).unwrap();
    let (pb, _) = load_run_params(&resumed_dir).unwrap();
    assert!(pa == pb, "final parameters differ");
}
