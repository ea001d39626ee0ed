"""A user's Python robot router against DSRQN and TSMTC on one day, all under KSubMR dispatch.

The Python router here sends each robot to an allowed neighbour that is unsensed (features
20-27 of DSRQN's state: 1 for an unsensed open neighbour, in action order), else to a random
allowed neighbour. Replace `python_router` with your own.

    pip install ./crates/urbanhuro-py
    python examples/python/compare_routers.py [--experiment experiments/tiny.toml] [--rvs 20]
"""

import argparse

import numpy as np

import urbanhuro

# Dir order of the actions: N, NE, E, SE, S, SW, W, NW, stay.


def python_router(obs, mask, rng):
    """One action per robot: an unsensed allowed neighbour if there is one, else any allowed."""
    unsensed = obs[:, 20:28] == 1.0  # the 8 neighbours in action order
    score = unsensed + 0.1 * rng.random((len(obs), 8))  # unsensed first, ties random
    score = np.where(mask[:, :8] == 1, score, -np.inf)
    actions = score.argmax(axis=1)
    actions[~np.isfinite(score.max(axis=1))] = urbanhuro.STAY
    return actions


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--experiment", default="experiments/tiny.toml")
    p.add_argument("--rvs", type=int, default=20)
    # A report seed (1-30); nothing here is tuned on it.
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args()

    env = urbanhuro.RobotFleetEnv(a.experiment, rvs=a.rvs, seed=a.seed, model="urbanhuro")
    obs, mask, active = env.reset_arrays()
    rng = np.random.default_rng(0)
    done = False
    while not done:
        obs, mask, reward, done = env.step_arrays(python_router(obs, mask, rng))
    mine = env.metrics()

    rows = urbanhuro.run(
        a.experiment,
        set={"sweep.models": ["urbanhuro", "ksubmr-tsmtc"], "sweep.rvs": [a.rvs], "sweep.seeds": [a.seed]},
        jobs=1,
    )
    print(f"{'router':>14} {'robot coverage':>15} {'coverage':>9} {'overdue/h':>9}")
    print(f"{'python':>14} {mine['rv_coverage_cells']:>15} {mine['coverage_cells']:>9} {mine['overdue_per_hour']:>9.2f}")
    for r in rows:
        name = {"urbanhuro": "DSRQN", "ksubmr-tsmtc": "TSMTC"}[r["model"]]
        print(f"{name:>14} {r['rv_coverage_cells']:>15} {r['coverage_cells']:>9} {float(r['overdue_per_hour']):>9.2f}")


if __name__ == "__main__":
    main()
