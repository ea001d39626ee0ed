"""A small DQN in plain numpy that trains robots of the tiny city for a few minutes on CPU,
through RobotFleetEnv's array face, then compares its greedy policy with random moves on a
held-out seed.

Seeds: it trains on seeds 201-210 (kept apart from the project's evaluation seeds 101-110 and
report seeds 1-30) and reports on seed 1.

One network (N_FEATURES = 71 -> 64 -> 9, ReLU) scores the 9 actions of every robot; each robot that moved in
a sub-step gives one transition (its state, action, the Eq. 2 reward it earned by the next
sub-step, its next state and mask). Double-DQN targets from a target network synced every 200
updates, Huber loss, Adam, epsilon-greedy among the allowed actions.

    pip install ./crates/urbanhuro-py
    python examples/python/numpy_dqn.py [--minutes 3]
"""

import argparse
import time

import numpy as np

import urbanhuro

EXP, RVS, WINDOW = "experiments/tiny.toml", 20, {"sim.duration_min": 60}


class Net:
    def __init__(self, rng, n_in, hidden=64, n_out=urbanhuro.N_ACTIONS):
        self.p = [rng.normal(0, np.sqrt(2 / n_in), (n_in, hidden)), np.zeros(hidden),
                  rng.normal(0, np.sqrt(1 / hidden), (hidden, n_out)), np.zeros(n_out)]
        self.m = [np.zeros_like(w) for w in self.p]
        self.v = [np.zeros_like(w) for w in self.p]
        self.t = 0

    def q(self, x, p=None):
        w1, b1, w2, b2 = p or self.p
        h = np.maximum(x @ w1 + b1, 0)
        return h @ w2 + b2, h

    def update(self, x, a, target, lr=1e-3):
        q, h = self.q(x)
        err = q[np.arange(len(a)), a] - target
        g = np.clip(err, -1, 1) / len(a)  # Huber gradient
        dq = np.zeros_like(q)
        dq[np.arange(len(a)), a] = g
        w1, b1, w2, b2 = self.p
        dh = (dq @ w2.T) * (h > 0)
        grads = [x.T @ dh, dh.sum(0), h.T @ dq, dq.sum(0)]
        self.t += 1
        for i, gr in enumerate(grads):
            self.m[i] = 0.9 * self.m[i] + 0.1 * gr
            self.v[i] = 0.999 * self.v[i] + 0.001 * gr * gr
            mh, vh = self.m[i] / (1 - 0.9 ** self.t), self.v[i] / (1 - 0.999 ** self.t)
            self.p[i] -= lr * mh / (np.sqrt(vh) + 1e-8)
        return float(np.mean(np.minimum(err ** 2, np.abs(err))))


def act(net, obs, mask, eps, rng):
    q, _ = net.q(obs)
    q = np.where(mask == 1, q, -np.inf)
    greedy = q.argmax(axis=1)
    explore = (rng.random(mask.shape) * mask).argmax(axis=1)
    return np.where(rng.random(len(obs)) < eps, explore, greedy)


def episode(env, seed, policy):
    obs, mask, active = env.reset_arrays(seed=seed)
    done, total, trans = False, 0.0, []
    while not done:
        a = policy(obs, mask)
        was = env._last[2].copy()
        nobs, nmask, reward, done = env.step_arrays(a)
        total += float(reward.sum())
        for i in np.flatnonzero(was):
            trans.append((obs[i].copy(), a[i], reward[i], nobs[i].copy(), nmask[i].copy(), done))
        obs, mask = nobs, nmask
    return total, trans, env.metrics()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=3.0)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    env = urbanhuro.RobotFleetEnv(EXP, rvs=RVS, seed=1, set=WINDOW)
    net = Net(rng, urbanhuro.N_FEATURES)
    target = [w.copy() for w in net.p]
    buf, cap, updates, ep = [], 50_000, 0, 0
    t0 = time.time()
    while time.time() - t0 < args.minutes * 60:
        eps = max(0.05, 1.0 - ep / 20)
        total, trans, m = episode(env, 201 + ep % 10, lambda o, k: act(net, o, k, eps, rng))
        buf = (buf + trans)[-cap:]
        losses = []
        for _ in range(len(trans) // 8):
            idx = rng.integers(0, len(buf), 128)
            s, a, r, s2, k2, d = map(np.array, zip(*[buf[i] for i in idx]))
            q2, _ = net.q(s2)
            a2 = np.where(k2 == 1, q2, -np.inf).argmax(axis=1)
            qt, _ = net.q(s2, target)
            y = r + 0.95 * qt[np.arange(len(a2)), a2] * (1 - d)
            losses.append(net.update(s, a, y))
            updates += 1
            if updates % 200 == 0:
                target = [w.copy() for w in net.p]
        print(f"episode {ep:3d} eps {eps:.2f} reward {total:8.1f} robot coverage "
              f"{m['rv_coverage_cells']:5d} loss {np.mean(losses) if losses else 0:.4f}")
        ep += 1
    for name, pol in [("DQN (greedy)", lambda o, k: act(net, o, k, 0.0, rng)),
                      ("random", lambda o, k: (rng.random(k.shape) * k).argmax(axis=1))]:
        total, _, m = episode(env, 1, pol)
        print(f"report seed 1, {name}: reward {total:.1f}, robot coverage {m['rv_coverage_cells']}")


if __name__ == "__main__":
    main()
