"""sb3-contrib's MaskablePPO on the dispatch environment (`gymnasium.make("urbanhuro/Dispatch-v0")`),
with the action masks, judged on seeds 101-110 against a random dispatcher and the shipped
KSubMR (the `urbanhuro` model, same DSRQN robots).

Each step is one slot: the KSubMR candidate (order, agent) pairs, best first by Eq. 5, in rows of
`[r_d, v_s, is_robot, spare capacity, minutes to the deadline]`; the action picks rows
(MultiBinary, rows past the candidates masked). Training episodes use seeds 1000+.

    pip install "urbanhuro[examples]"
    python examples/python/sb3_maskable_ppo_dispatch.py [--timesteps 20000] [--rvs 40]

Prints one JSON line per evaluated dispatcher: overdue orders per hour, orders delivered on time,
courier income per hour, revenue (the Eq. 1 return), over seeds 101-110
(docs/results/python-training.md has a run).
"""

import argparse
import json
import time

import gymnasium
import numpy as np
import torch
from sb3_contrib import MaskablePPO

import urbanhuro

EXPERIMENT = "tiny"  # a 4 km city, two hours at noon


class Seeds(gymnasium.Wrapper):
    """Training seeds 1000, 1001, ... (each reset a new day)."""

    def __init__(self, env):
        super().__init__(env)
        self.next = 1000

    def reset(self, seed=None, options=None):
        self.next += 1
        return self.env.reset(seed=self.next - 1, options=options)

    def action_masks(self):
        return self.env.unwrapped.action_masks()


def evaluate(make, policy, seeds):
    rows = []
    for s in seeds:
        env = make()
        obs, info = env.reset(seed=s)
        done, ret = False, 0.0
        while not done:
            obs, r, term, trunc, info = env.step(policy(env, obs))
            ret += r
            done = term or trunc
        m = env.unwrapped.metrics()
        m["revenue"] = ret
        rows.append(m)
    return rows


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--rvs", type=int, default=40)
    p.add_argument("--max-pairs", type=int, default=64)
    p.add_argument("--timesteps", type=int, default=20_000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--eval-seeds", default="101-110")
    a = p.parse_args()
    torch.set_num_threads(1)

    def make():
        return gymnasium.make("urbanhuro/Dispatch-v0", experiment=EXPERIMENT, rvs=a.rvs,
                              max_pairs=a.max_pairs, model="urbanhuro")

    t0 = time.time()
    model = MaskablePPO("MultiInputPolicy", Seeds(make()), n_steps=512, batch_size=128,
                        learning_rate=3e-4, gamma=0.99, seed=a.seed, verbose=0)
    model.learn(total_timesteps=a.timesteps)
    train_s = time.time() - t0

    lo, hi = map(int, a.eval_seeds.split("-"))
    seeds = list(range(lo, hi + 1))
    rng = np.random.default_rng(a.seed)

    def ppo(env, obs):
        act, _ = model.predict(obs, action_masks=env.unwrapped.action_masks(), deterministic=True)
        return act

    def uniform(env, obs):
        return (rng.random(a.max_pairs) < 0.5) & (obs["mask"] == 1)

    def summary(name, rows, extra=None):
        f = lambda k: float(np.mean([float(r[k]) for r in rows]))
        out = {"policy": name, "seeds": a.eval_seeds, "rvs": a.rvs,
               "overdue_per_hour": f("overdue_per_hour"),
               "delivered_on_time": f("delivered_on_time"),
               "courier_income_per_hour": f("courier_income_per_hour")}
        if "revenue" in rows[0]:
            out["revenue"] = f("revenue")
        out.update(extra or {})
        print(json.dumps(out), flush=True)

    summary("maskable-ppo", evaluate(make, ppo, seeds),
            {"train_s": round(train_s), "timesteps": a.timesteps})
    summary("random", evaluate(make, uniform, seeds))
    rows = urbanhuro.run(EXPERIMENT, set={"sweep.models": ["urbanhuro"], "sweep.rvs": [a.rvs],
                                          "sweep.seeds": seeds}, jobs=1)
    summary("ksubmr (shipped, Rust)", rows)


if __name__ == "__main__":
    main()
