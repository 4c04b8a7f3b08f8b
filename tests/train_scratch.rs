#![cfg(feature = "train")]
use burn::module::Module;
use burn::optim::{GradientsParams, Optimizer};
use burn::tensor::{Device, Distribution, Tensor};
use std::time::Instant;
use stylegestures::train::{
    init::init_params, model::read, model::TrainFlow, optim::*, run::device, BatchSource,
    RandomSource, TrainConfig,
};
use stylegestures_runtime::rng::Pcg32;

#[test]
#[ignore]
fn scratch_mm() {
    let dev = Device::flex();
    for (m, n) in [(7600usize, 256usize), (800, 256), (80, 256)] {
        let a: Tensor<2> = Tensor::random([m, 927], Distribution::Normal(0.0, 1.0), &dev);
        let w: Tensor<2> = Tensor::random([927, n], Distribution::Normal(0.0, 1.0), &dev);
        let g: Tensor<2> = Tensor::random([m, n], Distribution::Normal(0.0, 1.0), &dev);
        let t = Instant::now();
        let _ = a.clone().matmul(w.clone()).into_data();
        let f = 2.0 * m as f64 * 927.0 * n as f64;
        println!(
            "m {m} fwd a@w {:.1} GFLOP/s",
            f / t.elapsed().as_secs_f64() / 1e9
        );
        let t = Instant::now();
        let _ = a.clone().transpose().matmul(g.clone()).into_data();
        println!(
            "m {m} a^T@g {:.1} GFLOP/s",
            f / t.elapsed().as_secs_f64() / 1e9
        );
        let t = Instant::now();
        let _ = w
            .clone()
            .transpose()
            .matmul(a.clone().transpose())
            .into_data();
        println!(
            "m {m} w^T@a^T {:.1} GFLOP/s",
            f / t.elapsed().as_secs_f64() / 1e9
        );
    }
}

#[test]
#[ignore]
fn scratch_sections() {
    let cfg = TrainConfig {
        k: 4,
        hidden: 64,
        ..Default::default()
    };
    let (pose_dim, control_dim) = (45, 27);
    let src = RandomSource {
        pose_dim,
        control_dim,
        cond_dim: cfg.cond_dim(pose_dim, control_dim),
        frames: 95,
    };
    let dev = device().autodiff();
    let mut rng = Pcg32::new(cfg.seed);
    let params = init_params(&cfg, pose_dim, control_dim, &mut rng);
    let mut model = TrainFlow::from_params(&params, &dev);
    let mut optim = adam(&cfg);
    for i in 0..4 {
        let b = src.train_batch(&mut rng, 80);
        let t0 = Instant::now();
        let (x, c) = model.inputs(&b.x, &b.cond, 80, 95, &dev);
        let _ = read(x.clone().sum());
        let t1 = Instant::now();
        let loss = model.loss(x, c);
        let _ = read(loss.clone());
        let t2 = Instant::now();
        let mut grads = GradientsParams::from_grads(loss.backward(), &model);
        let t3 = Instant::now();
        clip_gradients(
            &model,
            &mut grads,
            cfg.effective_clip_value(),
            cfg.effective_clip_norm(),
        );
        let t4 = Instant::now();
        model = optim.step(1e-4, model, grads);
        let _ = read(model.steps[0].actnorm.bias.val());
        let t5 = Instant::now();
        println!(
            "step {i}: inputs {:.3} fwd {:.3} bwd {:.3} clip {:.3} adam {:.3} total {:.3}",
            (t1 - t0).as_secs_f64(),
            (t2 - t1).as_secs_f64(),
            (t3 - t2).as_secs_f64(),
            (t4 - t3).as_secs_f64(),
            (t5 - t4).as_secs_f64(),
            (t5 - t0).as_secs_f64()
        );
    }
}
