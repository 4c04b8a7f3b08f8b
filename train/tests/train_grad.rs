//! Autodiff gradients of the training loss against central finite differences of the
//! independent f64 likelihood (`stylegestures::flow::likelihood::nll` on the exported f32 blob), on
//! a tiny flow with non-trivial parameters. Burn's loss itself is compared with the same
//! oracle, so neither can agree with the other for a shared wrong reason.

use burn::module::{Module, ModuleMapper, Param};
use burn::optim::GradientsParams;
use burn::tensor::Tensor;
use stylegestures::flow::export::{build_blob, BlobMeta, Quant};
use stylegestures::flow::params::FlowParams;
use stylegestures_runtime::rng::Pcg32;
use stylegestures_train::train::{
    init::init_params, model::read, model::TrainFlow, run::device, Cell, PriorKind, TrainConfig,
};
use stylegestures_weights::PadMode;

struct GradsAsParams<'a>(&'a GradientsParams);

impl ModuleMapper for GradsAsParams<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let id = param.id;
        let g = self.0.get::<D>(id);
        param.map(|t| g.unwrap_or_else(|| t.zeros_like()))
    }
}

type Field = fn(&mut FlowParams, usize) -> &mut Vec<f32>;

fn fields() -> Vec<(&'static str, Field)> {
    vec![
        ("actnorm_bias", |p, k| &mut p.steps[k].actnorm_bias),
        ("actnorm_logs", |p, k| &mut p.steps[k].actnorm_logs),
        ("l", |p, k| &mut p.steps[k].l),
        ("u", |p, k| &mut p.steps[k].u),
        ("log_s", |p, k| &mut p.steps[k].log_s),
        ("rnn0.w_ih", |p, k| &mut p.steps[k].layers[0].w_ih),
        ("rnn0.w_hh", |p, k| &mut p.steps[k].layers[0].w_hh),
        ("rnn0.b_ih", |p, k| &mut p.steps[k].layers[0].b_ih),
        ("rnn1.w_ih", |p, k| &mut p.steps[k].layers[1].w_ih),
        ("rnn1.b_hh", |p, k| &mut p.steps[k].layers[1].b_hh),
        ("out_w", |p, k| &mut p.steps[k].out_w),
        ("out_b", |p, k| &mut p.steps[k].out_b),
    ]
}

fn check(cell: Cell, prior: PriorKind) {
    let cfg = TrainConfig {
        k: 2,
        hidden: 8,
        cell,
        prior,
        df: 5.0,
        seqlen: 2,
        lookahead: 1,
        ..TrainConfig::default()
    };
    let (d, ctrl, b, t) = (6, 2, 3, 5);
    let cond_dim = cfg.cond_dim(d, ctrl);
    let mut rng = Pcg32::new(7);
    let mut p = init_params(&cfg, d, ctrl, &mut rng);
    // Non-trivial values everywhere (the output layer starts at zero).
    let mut spare = None;
    for k in 0..cfg.k {
        for (_, f) in fields() {
            for v in f(&mut p, k).iter_mut() {
                *v += 0.3 * rng.normal(&mut spare);
            }
        }
    }
    let x: Vec<f32> = (0..b * d * t).map(|_| rng.normal(&mut spare)).collect();
    let cond: Vec<f32> = (0..b * cond_dim * t)
        .map(|_| rng.normal(&mut spare))
        .collect();
    // The oracle: the f64 forward direction of the host, on the f32 blob the trainer exports.
    let mut meta = BlobMeta::stylegestures_default(16000, PadMode::Reflect, d, ctrl);
    // The blob's front end needs as many mel bands as control features; this tiny flow has 2.
    meta.n_mels = ctrl as u16;
    let loss_of = |p: &FlowParams| -> f64 {
        let blob = build_blob(p, &meta, Quant::F32).expect("export");
        let model = stylegestures::flow::synthesis::model(&blob).expect("blob loads");
        let n = stylegestures::flow::likelihood::nll(&model, &x, &cond, b, t).expect("oracle nll");
        n.iter().sum::<f64>() / n.len() as f64
    };

    let dev = device().autodiff();
    let model = TrainFlow::from_params(&p, &dev);
    let (xt, ct) = model.inputs(&x, &cond, b, t, &dev);
    let loss = model.loss(xt, ct);
    let l0 = read(loss.clone())[0] as f64;
    let oracle = loss_of(&p);
    // 1e-4 relative: the conformance budget of burn's f32 likelihood against the reference.
    assert!(
        (l0 - oracle).abs() < 1e-4 * oracle.abs().max(1.0),
        "burn loss {l0} vs f64 oracle {oracle}"
    );
    let grads = GradientsParams::from_grads(loss.backward(), &model);
    let g = model.valid().map(&mut GradsAsParams(&grads)).to_params();

    let eps = 5e-3f32;
    let mut checked = 0;
    let mut worst = 0f64;
    for k in 0..cfg.k {
        for (name, f) in fields() {
            let mut gp = g.clone();
            let gv = f(&mut gp, k).clone();
            // The 5 entries with the largest gradient, plus 3 more spread over the tensor.
            let mut idx: Vec<usize> = (0..gv.len()).collect();
            idx.sort_by(|&a, &b| gv[b].abs().total_cmp(&gv[a].abs()));
            let mut pick: Vec<usize> = idx[..5.min(idx.len())].to_vec();
            for j in 1..=3 {
                pick.push(idx[(j * idx.len() / 4).min(idx.len() - 1)]);
            }
            for i in pick {
                let an = gv[i] as f64;
                if an.abs() < 1e-2 {
                    continue;
                }
                let mut pp = p.clone();
                let orig = f(&mut pp, k)[i];
                f(&mut pp, k)[i] = orig + eps;
                let up = loss_of(&pp);
                f(&mut pp, k)[i] = orig - eps;
                let dn = loss_of(&pp);
                let fd = (up - dn) / (2.0 * eps as f64);
                let err = (fd - an).abs() / an.abs();
                worst = worst.max(err);
                assert!(
                    (fd - an).abs() <= 0.03 * an.abs() + 3e-3,
                    "{cell:?} {prior:?} step {k} {name}[{i}]: autodiff {an:.6} vs finite difference {fd:.6}"
                );
                checked += 1;
            }
        }
    }
    println!("{cell:?} {prior:?}: {checked} entries checked, worst relative error {worst:.3e}");
    assert!(
        checked >= 60,
        "only {checked} entries had a usable gradient"
    );
}

#[test]
fn gradients_lstm_normal() {
    check(Cell::Lstm, PriorKind::Normal);
}

#[test]
fn gradients_gru_student_t() {
    check(Cell::Gru, PriorKind::StudentT);
}
