//! One training step's loss and gradients: the whole batch at once, or in parts that run at
//! the same time (the config's `batch_chunks`).

use anyhow::{ensure, Context, Result};
use burn::optim::GradientsParams;
use burn::tensor::Device;
use rayon::prelude::*;

use super::data::TrainBatch;
use super::model::{read, TrainFlow};
use super::optim::add_gradients;
use stylegestures::flow::params::FlowParams;

/// Builds the autodiff model and sets the ActNorm flags.
pub(super) fn model_from(params: &FlowParams, flags: &[bool], dev: &Device) -> TrainFlow {
    let mut m = TrainFlow::from_params(params, dev);
    m.set_initialised(flags);
    m
}

/// The batch as the model's input tensors, after checking its sizes against the model.
pub(super) fn batch_tensors(
    model: &TrainFlow,
    b: &TrainBatch,
    dev: &Device,
) -> Result<(burn::tensor::Tensor<3>, burn::tensor::Tensor<3>)> {
    b.check()?;
    ensure!(
        b.pose_dim == model.pose_dim && b.cond_dim == model.cond_dim(),
        "batch has pose/cond dims {}/{}, the model {}/{}",
        b.pose_dim,
        b.cond_dim,
        model.pose_dim,
        model.cond_dim()
    );
    Ok(model.inputs(&b.x, &b.cond, b.batch, b.frames, dev))
}

/// The loss (the mean nll over every item of `batch`) and its gradients, computed over
/// `chunks` consecutive parts of the batch, each scaled by its share of the items, on the
/// current rayon pool (in parallel when it has several threads) and summed in part order:
/// the result depends on `chunks` but not on the number of threads. One chunk is the plain
/// whole-batch step.
pub(super) fn loss_and_grads(
    model: &TrainFlow,
    batch: &TrainBatch,
    chunks: usize,
    dev: &Device,
) -> Result<(f64, GradientsParams)> {
    if chunks <= 1 {
        let (x, c) = batch_tensors(model, batch, dev)?;
        let loss_t = model.loss(x, c);
        let loss = read(loss_t.clone())[0] as f64;
        return Ok((loss, GradientsParams::from_grads(loss_t.backward(), model)));
    }
    let n = batch.batch as f64;
    let parts = batch.split(chunks);
    // Every part after the first works on a copy of the model: burn's autodiff merges graphs
    // that share parameter nodes into one, behind one lock, which would serialise the parts
    // (and deadlock when a part's backward, holding that lock, picks up another part's task
    // on the rayon pool). The copies have the same parameter ids, so the gradients add up.
    let params = model.to_params();
    let flags = model.initialised_flags();
    let copies: Vec<TrainFlow> = (1..parts.len())
        .map(|_| model_from(&params, &flags, dev))
        .collect();
    let parts: Vec<Result<(f64, GradientsParams)>> = parts
        .par_iter()
        .enumerate()
        .map(|(i, part)| {
            let model = if i == 0 { model } else { &copies[i - 1] };
            let (x, c) = batch_tensors(model, part, dev)?;
            let loss_t = model.loss(x, c).mul_scalar(part.batch as f64 / n);
            let loss = read(loss_t.clone())[0] as f64;
            Ok((loss, GradientsParams::from_grads(loss_t.backward(), model)))
        })
        .collect();
    let mut total = 0.0;
    let mut grads: Option<GradientsParams> = None;
    for part in parts {
        let (loss, mut g) = part?;
        total += loss;
        match grads.as_mut() {
            Some(acc) => add_gradients(model, acc, &mut g),
            None => grads = Some(g),
        }
    }
    Ok((total, grads.context("no batch chunks")?))
}
