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

/// n-step returns: a full chain stores its oldest transition with the discounted rewards of its
/// `n` moves and a bootstrap `n` moves later; a chain that ends stores every waiting transition
/// with what it has; with `n_step = 1` every transition is the one-step one.
#[test]
fn n_step_chains_store_discounted_rewards_and_their_move_counts() {
    let f = N_FEATURES;
    let cfg = DsrqnConfig {
        gamma: 0.5,
        n_step: 3,
        ..DsrqnConfig::default()
    };
    let state = |v: f32| vec![v; f];
    let mut replay = ReplayBuffer::new(16, f);
    let mut chain: VecDeque<Open> = VecDeque::new();
    let mask = [true; 8];
    for (i, r) in [1.0, 2.0, 3.0].into_iter().enumerate() {
        // Reaching the state after a move completes nothing until three wait.
        let (n, _) = close(
            &mut chain,
            &mut replay,
            &state(i as f32),
            &mask,
            &cfg,
            false,
        );
        assert_eq!(n, 0);
        chain.push_back(Open {
            s: state(i as f32),
            a: i as u8,
            r,
        });
    }
    let (n, own) = close(&mut chain, &mut replay, &state(3.0), &mask, &cfg, false);
    assert_eq!((n, own), (1, 1.0));
    assert_eq!(replay.reward, vec![1.0 + 0.5 * 2.0 + 0.25 * 3.0]);
    assert_eq!(chain.len(), 2);
    // The chain ends at state 3: the two waiting transitions, with 2 and 1 moves.
    let (n, own) = close(&mut chain, &mut replay, &state(3.0), &mask, &cfg, true);
    assert_eq!((n, own), (2, 5.0));
    assert!(chain.is_empty());
    assert_eq!(replay.reward, vec![2.75, 2.0 + 0.5 * 3.0, 3.0]);
    assert_eq!(replay.action, vec![0, 1, 2]);
    let mut b = crate::replay::Batch::default();
    let mut rng = stream(1, 0);
    replay.sample(64, &mut rng, &mut b);
    for (r, k) in b.reward.iter().zip(&b.steps) {
        let want = if *r == 2.75 {
            3
        } else if *r == 3.5 {
            2
        } else {
            1
        };
        assert_eq!(*k, want, "reward {r}");
    }
    // One-step: each state stores the transition before it at once.
    let one = DsrqnConfig {
        n_step: 1,
        ..cfg.clone()
    };
    chain.push_back(Open {
        s: state(0.0),
        a: 0,
        r: 4.0,
    });
    assert_eq!(
        close(&mut chain, &mut replay, &state(1.0), &mask, &one, false),
        (1, 4.0)
    );
    assert_eq!(*replay.reward.last().unwrap(), 4.0);
}

/// The imitation loss (`dsrqn.imitation_weight`, DQfD's large margin): with every state of the
/// buffer labelled, the step's loss grows by `lambda * mean_i (max_a [Q(s_i, a) + l(e_i, a)] -
/// Q(s_i, e_i))`, and its gradients by burn's autodiff of that expression in tensor operations
/// (max over the moves, gather at the teacher's move); with no weight nothing changes.
#[test]
fn imitation_margin_loss_matches_the_tensor_loss() {
    let lambda = 0.5;
    let run = |weight: f64| {
        let mut l = random_learner(512);
        l.cfg.imitation_weight = weight;
        for a in l.replay.action.iter_mut() {
            let mv = *a & 7;
            *a = action_byte(mv, Some((mv + 3) % 8));
        }
        let (loss, net, gp) = l.loss_gradients().expect("finite loss");
        (loss, net, gp, l)
    };
    let (plain, net0, mut gp0, _) = run(0.0);
    let (with, net1, mut gp1, l) = run(lambda);
    let b = l.cfg.batch_size;
    let m = l.cfg.imitation_margin as f32;
    let batch = &l.batch;
    assert!(batch.teacher.iter().all(Option::is_some));
    let mut q = Vec::new();
    l.online
        .forward_serial(&batch.state, b, &mut Scratch::default(), &mut q);
    let mut expect = 0.0f64;
    let mut margin = vec![0.0f32; b * N_ACTIONS];
    let mut e_idx = Vec::with_capacity(b);
    for i in 0..b {
        let e = batch.teacher[i].unwrap() as usize;
        e_idx.push(e as i64);
        let row = &q[i * N_ACTIONS..(i + 1) * N_ACTIONS];
        let top = (0..N_ACTIONS)
            .map(|a| row[a] + if a == e { 0.0 } else { m })
            .fold(f32::NEG_INFINITY, f32::max);
        expect += (top - row[e]) as f64;
        for a in 0..N_ACTIONS {
            margin[i * N_ACTIONS + a] = if a == e { 0.0 } else { m };
        }
    }
    let expect = lambda * expect / b as f64;
    assert!(
        expect > 0.0,
        "the teacher's moves already win by the margin"
    );
    assert!(
        (with - plain - expect).abs() <= 1e-4 * expect.max(1.0),
        "{with} - {plain} vs {expect}"
    );
    let dev = &l.device;
    let rnet = QNet::from_mlp(&l.online, dev);
    let x = Tensor::<2>::from_data(TensorData::new(batch.state.clone(), [b, N_FEATURES]), dev);
    let qt = rnet.forward(x);
    let lt = Tensor::<2>::from_data(TensorData::new(margin, [b, N_ACTIONS]), dev);
    let et = Tensor::<2, Int>::from_data(TensorData::new(e_idx, [b, 1]), dev);
    let rloss = ((qt.clone() + lt).max_dim(1) - qt.gather(1, et))
        .mean()
        .mul_scalar(lambda as f32);
    let mut rgp = GradientsParams::from_grads(rloss.backward(), &rnet);
    let ids = (net0.param_ids(), net1.param_ids(), rnet.param_ids());
    for i in 0..ids.0.len() {
        let get = |gp: &mut GradientsParams, id| -> Vec<f32> {
            let d = if i % 2 == 0 {
                gp.remove::<2>(id).unwrap().into_data()
            } else {
                gp.remove::<1>(id).unwrap().into_data()
            };
            d.try_to_vec::<f32>().unwrap()
        };
        let (g0, g1, r) = (
            get(&mut gp0, ids.0[i]),
            get(&mut gp1, ids.1[i]),
            get(&mut rgp, ids.2[i]),
        );
        let scale = r.iter().fold(0.0f32, |s, v| s.max(v.abs()));
        assert!(scale > 0.0, "parameter {i} has no imitation gradient");
        for (k, ((u0, u1), v)) in g0.iter().zip(&g1).zip(&r).enumerate() {
            assert!(
                (u1 - u0 - v).abs() <= 1e-4 * scale,
                "parameter {i}[{k}]: {} vs {v}",
                u1 - u0
            );
        }
    }
}
