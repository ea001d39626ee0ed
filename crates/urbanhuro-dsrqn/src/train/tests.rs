//! Tests of the training step of [`super`]: the closed-form Huber gradient against burn's
//! autodiff of the tensor loss.

use super::*;
use crate::bench::random_learner;
use crate::features::N_FEATURES;
use burn::tensor::Int;

/// The closed-form Huber gradient back-propagated as `sum(Q * C)` gives burn's gradients of
/// the Huber loss written in tensor operations (gather, abs, clamp, square, mean), and the
/// same loss value.
#[test]
fn huber_surrogate_matches_the_tensor_loss() {
    let mut l = random_learner(512);
    // Make some errors exceed delta so that both branches of the loss are used; plain DQN
    // targets, which the reference below computes.
    l.cfg.huber_delta = 0.3;
    l.cfg.double_dqn = false;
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

/// Double DQN targets: the online weights choose the next move, the target weights value it.
/// The step's loss equals the Huber loss against those targets computed here, and differs from
/// the plain DQN step's on the same batch (the two networks disagree on some argmax).
#[test]
fn double_dqn_targets_value_the_online_argmax_with_the_target_weights() {
    let loss_of = |double: bool| {
        let mut l = random_learner(512);
        l.cfg.double_dqn = double;
        l.target = Mlp::init(l.arch.clone(), &mut stream(7, 0));
        let (loss, _, _) = l.loss_gradients().expect("finite loss");
        (loss, l)
    };
    let (plain, _) = loss_of(false);
    let (double, l) = loss_of(true);
    let b = l.cfg.batch_size;
    let batch = &l.batch;
    let (mut tq, mut oq, mut q) = (Vec::new(), Vec::new(), Vec::new());
    l.target
        .forward_serial(&batch.next, b, &mut Scratch::default(), &mut tq);
    l.online
        .forward_serial(&batch.next, b, &mut Scratch::default(), &mut oq);
    l.online
        .forward_serial(&batch.state, b, &mut Scratch::default(), &mut q);
    let mut disagree = 0;
    let mut expect = 0.0f64;
    for i in 0..b {
        let row = i * N_ACTIONS..(i + 1) * N_ACTIONS;
        let next = if batch.done[i] {
            0.0
        } else {
            let k = masked_argmax(&oq[row.clone()], &batch.mask[i]);
            disagree += (k != masked_argmax(&tq[row.clone()], &batch.mask[i])) as usize;
            k.map_or(0.0, |k| tq[row.clone()][k])
        };
        let y = batch.reward[i] + l.cfg.gamma as f32 * next;
        let d = (q[i * N_ACTIONS + batch.action[i] as usize] - y).abs() as f64;
        let delta = l.cfg.huber_delta;
        expect += if d <= delta {
            0.5 * d * d
        } else {
            delta * (d - 0.5 * delta)
        };
    }
    let expect = expect / b as f64;
    assert!(disagree > 0, "the networks agree on every argmax");
    assert!(
        (double - expect).abs() <= 1e-4 * expect.max(1.0),
        "{double} vs {expect}"
    );
    assert!((double - plain).abs() > 1e-6, "{double} equals {plain}");
}
