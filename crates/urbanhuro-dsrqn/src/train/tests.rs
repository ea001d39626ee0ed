//! Tests of the training step of [`super`]: the closed-form Huber gradient against burn's
//! autodiff of the tensor loss.

use super::*;
use crate::bench::random_learner;
use burn::tensor::Int;

/// The closed-form Huber gradient back-propagated as `sum(Q * C)` gives burn's gradients of
/// the Huber loss written in tensor operations (gather, abs, clamp, square, mean), and the
/// same loss value.
#[test]
fn huber_surrogate_matches_the_tensor_loss() {
    let mut l = random_learner(512);
    // Make some errors exceed delta so that both branches of the loss are used.
    l.cfg.huber_delta = 0.3;
    l.target = Mlp::init(l.arch.clone(), &mut stream(7, 0));
    let (loss, net, mut gp) = l.loss_gradients().expect("finite loss");
    // The reference, on the batch the step sampled.
    let b = l.cfg.batch_size;
    let dev = &l.device;
    let batch = &l.batch;
    let mut tq = Vec::new();
    l.target
        .forward_serial(&batch.next, b, &mut Scratch::default(), &mut tq);
    let y: Vec<f32> = (0..b)
        .map(|i| {
            let next = if batch.done[i] {
                0.0
            } else {
                masked_max(&tq[i * N_ACTIONS..(i + 1) * N_ACTIONS], &batch.mask[i]).unwrap_or(0.0)
            };
            batch.reward[i] + l.cfg.gamma as f32 * next
        })
        .collect();
    let rnet = QNet::from_mlp(&l.online, dev);
    let x = Tensor::<2>::from_data(TensorData::new(batch.state.clone(), [b, N_FEATURES]), dev);
    let a = Tensor::<2, Int>::from_data(TensorData::new(batch.action.clone(), [b, 1]), dev);
    let qa = rnet.forward(x).gather(1, a);
    let qa_v = qa.clone().into_data().try_to_vec::<f32>().unwrap();
    let delta = l.cfg.huber_delta;
    let beyond = qa_v
        .iter()
        .zip(&y)
        .filter(|(q, y)| ((*q - *y).abs() as f64) > delta)
        .count();
    assert!(
        beyond > 0 && beyond < b,
        "both branches of the loss: {beyond} of {b} beyond delta"
    );
    let y = Tensor::<2>::from_data(TensorData::new(y, [b, 1]), dev);
    let abs = (qa - y).abs();
    let quad = abs.clone().clamp_max(delta);
    let lin = abs - quad.clone();
    let rloss = (quad.square().mul_scalar(0.5) + lin.mul_scalar(delta)).mean();
    let rloss_v = rloss.clone().into_scalar::<f32>() as f64;
    let mut rgp = GradientsParams::from_grads(rloss.backward(), &rnet);
    assert!(
        (loss - rloss_v).abs() <= 1e-5 * rloss_v.abs().max(1.0),
        "{loss} vs {rloss_v}"
    );
    for (i, (&id, &rid)) in net.param_ids().iter().zip(&rnet.param_ids()).enumerate() {
        let (g, r) = if i % 2 == 0 {
            (
                gp.remove::<2>(id).unwrap().into_data(),
                rgp.remove::<2>(rid).unwrap().into_data(),
            )
        } else {
            (
                gp.remove::<1>(id).unwrap().into_data(),
                rgp.remove::<1>(rid).unwrap().into_data(),
            )
        };
        let (g, r) = (
            g.try_to_vec::<f32>().unwrap(),
            r.try_to_vec::<f32>().unwrap(),
        );
        let scale = r.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(scale > 0.0, "parameter {i} has no gradient");
        for (k, (u, v)) in g.iter().zip(&r).enumerate() {
            assert!(
                (u - v).abs() <= 1e-4 * scale,
                "parameter {i}[{k}]: {u} vs {v}"
            );
        }
    }
}
