"""``python -m urbanhuro.bench``: robot sub-steps per second at 1,000 robots with random allowed
actions, stepped from Python through ``RobotFleetEnv.step_arrays`` and the same run driven from
Rust (``_core.drive_random``), side by side; prints one JSON object.

Options: ``--experiment FILE`` (default experiments/quick.toml), ``--rvs N`` (1000),
``--steps N`` (steps of each side, default 2000), ``--model NAME`` (urbanhuro).
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from . import RobotFleetEnv, _core


def main() -> None:
    p = argparse.ArgumentParser(prog="python -m urbanhuro.bench")
    p.add_argument("--experiment", default="experiments/quick.toml")
    p.add_argument("--rvs", type=int, default=1000)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--model", default="urbanhuro")
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args()

    env = RobotFleetEnv(a.experiment, rvs=a.rvs, seed=a.seed, model=a.model)
    obs, mask, active = env.reset_arrays()
    rng = np.random.default_rng(a.seed)
    steps, moves = 0, 0
    t0 = time.perf_counter()
    done = False
    while steps < a.steps and not done:
        # A uniformly random allowed action per robot, vectorised.
        u = rng.random(mask.shape) * mask
        actions = u.argmax(axis=1)
        moves += int(env._last[2].sum())
        obs, mask, reward, done = env.step_arrays(actions)
        steps += 1
    py_s = time.perf_counter() - t0

    r_steps, r_moves, r_s = _core.drive_random(a.experiment, a.model, a.rvs, a.seed, [], a.steps)
    out = {
        "bench": "python_step_arrays",
        "experiment": a.experiment,
        "model": a.model,
        "rvs": a.rvs,
        "python_steps": steps,
        "python_robot_substeps_per_s": moves / py_s,
        "rust_steps": r_steps,
        "rust_robot_substeps_per_s": r_moves / r_s,
        "ratio": (moves / py_s) / (r_moves / r_s),
        "python": platform.python_version(),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
