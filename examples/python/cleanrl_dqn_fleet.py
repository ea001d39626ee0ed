"""A shared-policy DQN for the robot fleet in the style of CleanRL (one file, PyTorch), on
RobotFleetEnv's array face, judged on seeds 101-110 against a random policy and the shipped
Rust DSRQN (the `urbanhuro` model) with the same KSubMR dispatch inside.

Every robot is one agent of one Q-network over DSRQN's 71-value state (`N_FEATURES`): each
step, the robots awaiting a move act epsilon-greedily among their allowed actions (the mask),
and their transition (state, action, Eq. 2 reward until their next move, next state) goes into
one replay buffer. Training episodes use seeds 1000+ (never an evaluation or report seed).

    pip install "urbanhuro[examples]"     # or: pip install torch, and the wheel
    python examples/python/cleanrl_dqn_fleet.py [--minutes 5] [--rvs 40]

Prints one JSON line per evaluated policy: robot-sensed cells, overdue orders per hour, the
fleet's Eq. 2 return, over seeds 101-110 (docs/results/python-training.md has a run).
"""

import argparse
import json
import random
import time

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

import urbanhuro

EXPERIMENT = "tiny"  # a 4 km city, two hours at noon


class QNetwork(nn.Module):
    def __init__(self, n_in, n_out):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(n_in, 128), nn.ReLU(), nn.Linear(128, 128), nn.ReLU(),
                                 nn.Linear(128, n_out))

    def forward(self, x):
        return self.net(x)


def masked_argmax(q, mask):
    return torch.where(mask.bool(), q, torch.full_like(q, -1e9)).argmax(dim=1)


class Replay:
    """A ring buffer of single-robot transitions."""

    def __init__(self, size, n):
        self.o = np.zeros((size, n), np.float32)
        self.o2 = np.zeros((size, n), np.float32)
        self.m2 = np.zeros((size, urbanhuro.N_ACTIONS), np.int8)
        self.a = np.zeros(size, np.int64)
        self.r = np.zeros(size, np.float32)
        self.d = np.zeros(size, np.float32)
        self.size, self.i, self.full = size, 0, False

    def add(self, o, a, r, o2, m2, d):
        k = len(a)
        idx = (self.i + np.arange(k)) % self.size
        self.o[idx], self.a[idx], self.r[idx], self.o2[idx], self.m2[idx], self.d[idx] = o, a, r, o2, m2, d
        self.full |= self.i + k >= self.size
        self.i = (self.i + k) % self.size

    def sample(self, b, rng):
        idx = rng.integers(0, self.size if self.full else self.i, b)
        t = lambda x: torch.as_tensor(x[idx])
        return t(self.o), t(self.a), t(self.r), t(self.o2), t(self.m2), t(self.d)


def episode(env, seed, act):
    """Runs one window with `act(obs, mask, active) -> actions`; returns the metrics and the
    fleet's Eq. 2 return."""
    obs, mask, active = env.reset_arrays(seed=seed)
    done, ret = False, 0.0
    while not done:
        obs, mask, reward, done = env.step_arrays(act(obs, mask, env.active))
        ret += float(reward.sum())
    return env.metrics(), ret


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--rvs", type=int, default=40)
    p.add_argument("--minutes", type=float, default=5.0, help="training wall-clock budget")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--lr", type=float, default=2.5e-4)
    p.add_argument("--gamma", type=float, default=0.95)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--buffer", type=int, default=200_000)
    p.add_argument("--target-every", type=int, default=500)
    p.add_argument("--eps-steps", type=int, default=3000, help="steps from eps 1.0 to 0.05")
    p.add_argument("--eval-seeds", default="101-110")
    a = p.parse_args()

    random.seed(a.seed)
    np.random.seed(a.seed)
    torch.manual_seed(a.seed)
    torch.set_num_threads(1)
    rng = np.random.default_rng(a.seed)
    env = urbanhuro.RobotFleetEnv(EXPERIMENT, rvs=a.rvs, seed=1000, model="urbanhuro")
    q, target = QNetwork(urbanhuro.N_FEATURES, urbanhuro.N_ACTIONS), QNetwork(
        urbanhuro.N_FEATURES, urbanhuro.N_ACTIONS)
    target.load_state_dict(q.state_dict())
    opt = torch.optim.Adam(q.parameters(), lr=a.lr)
    rb = Replay(a.buffer, urbanhuro.N_FEATURES)

    t0, step, episodes = time.time(), 0, 0
    while time.time() - t0 < a.minutes * 60:
        obs, mask, active = env.reset_arrays(seed=1000 + episodes)
        episodes += 1
        # The last move of each robot, waiting for its next state: (obs, action, reward since).
        pend_o = np.zeros_like(obs)
        pend_a = np.zeros(a.rvs, np.int64)
        pend_r = np.zeros(a.rvs, np.float32)
        pending = np.zeros(a.rvs, bool)
        done = False
        while not done and time.time() - t0 < a.minutes * 60:
            act_now = env.active.copy()
            # A robot about to move again closes its previous transition with this state.
            close = pending & act_now
            if close.any():
                rb.add(pend_o[close], pend_a[close], pend_r[close], obs[close], mask[close],
                       np.zeros(close.sum()))
            eps = max(0.05, 1.0 - 0.95 * step / a.eps_steps)
            with torch.no_grad():
                greedy = masked_argmax(q(torch.tensor(obs)), torch.tensor(mask)).numpy()
            rand = (rng.random(mask.shape) * mask).argmax(axis=1)
            actions = np.where(rng.random(a.rvs) < eps, rand, greedy)
            pend_o[act_now], pend_a[act_now], pend_r[act_now] = obs[act_now], actions[act_now], 0.0
            pending |= act_now
            obs, mask, reward, done = env.step_arrays(actions)
            pend_r += reward
            if done:  # the window's end closes every open transition
                rb.add(pend_o[pending], pend_a[pending], pend_r[pending], obs[pending],
                       mask[pending], np.ones(pending.sum()))
            step += 1
            if rb.i > a.batch or rb.full:
                o, ac, r, o2, m2, d = rb.sample(a.batch, rng)
                with torch.no_grad():
                    nxt = target(o2).masked_fill(~m2.bool(), -1e9).max(dim=1).values
                    y = r + a.gamma * nxt * (1 - d)
                loss = F.smooth_l1_loss(q(o).gather(1, ac[:, None]).squeeze(1), y)
                opt.zero_grad()
                loss.backward()
                opt.step()
            if step % a.target_every == 0:
                target.load_state_dict(q.state_dict())
    train_s = time.time() - t0

    lo, hi = map(int, a.eval_seeds.split("-"))
    seeds = list(range(lo, hi + 1))

    def dqn(obs, mask, active):
        with torch.no_grad():
            return masked_argmax(q(torch.tensor(obs)), torch.tensor(mask)).numpy()

    def uniform(obs, mask, active):
        return (rng.random(mask.shape) * mask).argmax(axis=1)

    def summary(name, rows, extra=None):
        out = {"policy": name, "seeds": a.eval_seeds, "rvs": a.rvs,
               "rv_coverage_cells": float(np.mean([float(r["rv_coverage_cells"]) for r in rows])),
               "overdue_per_hour": float(np.mean([float(r["overdue_per_hour"]) for r in rows]))}
        out.update(extra or {})
        print(json.dumps(out), flush=True)

    for name, pol in [("cleanrl-dqn", dqn), ("random", uniform)]:
        res = [episode(env, s, pol) for s in seeds]
        summary(name, [m for m, _ in res], {"eq2_return": float(np.mean([r for _, r in res])),
                                            "train_s": round(train_s) if name == "cleanrl-dqn" else 0,
                                            "train_steps": step, "train_episodes": episodes})
    rows = urbanhuro.run(EXPERIMENT, set={"sweep.models": ["urbanhuro"], "sweep.rvs": [a.rvs],
                                          "sweep.seeds": seeds}, jobs=1)
    summary("dsrqn (shipped, Rust)", rows)


if __name__ == "__main__":
    main()
