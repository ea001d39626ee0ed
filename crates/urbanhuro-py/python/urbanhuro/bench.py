"""``python -m urbanhuro.bench``: throughput of the Python environments, one JSON object.

* default: robot sub-steps per second at 1,000 robots with random allowed actions, stepped from
  Python through ``RobotFleetEnv.step_arrays`` and the same run driven from Rust
  (``_core.drive_random``), side by side.
* ``--vector N``: steps per second of one :class:`RobotFleetEnv` and of a
  :class:`RobotFleetVecEnv` of ``N`` runs (all runs' steps counted), and the same for
  :class:`DispatchEnv` / :class:`DispatchVecEnv` (picking every candidate); ``ratio`` is the
  vector form's over one run's (the target is at least ``0.8 N`` on ``N`` cores).
* ``--render``: milliseconds per step of ``RobotFleetEnv`` with and without
  ``render_mode="rgb_array"`` (a frame every step) and the frame's size.

Options: ``--experiment FILE`` (default experiments/quick.toml), ``--rvs N`` (1000),
``--steps N`` (steps of each side, default 2000), ``--model NAME`` (urbanhuro).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from . import DispatchEnv, DispatchVecEnv, RobotFleetEnv, RobotFleetVecEnv, _core
from ._data import experiment_path


def _random(rng, mask):
    """A uniformly random allowed action per robot, vectorised (any leading axes)."""
    return (rng.random(mask.shape) * mask).argmax(axis=-1)


def python_vs_rust(a) -> dict:
    env = RobotFleetEnv(a.experiment, rvs=a.rvs, seed=a.seed, model=a.model)
    obs, mask, active = env.reset_arrays()
    rng = np.random.default_rng(a.seed)
    steps, moves = 0, 0
    t0 = time.perf_counter()
    done = False
    while steps < a.steps and not done:
        moves += int(env.active.sum())
        obs, mask, reward, done = env.step_arrays(_random(rng, mask))
        steps += 1
    py_s = time.perf_counter() - t0
    r_steps, r_moves, r_s = _core.drive_random(experiment_path(a.experiment), a.model, a.rvs,
                                               a.seed, [], a.steps)
    return {
        "bench": "python_step_arrays",
        "python_steps": steps,
        "python_robot_substeps_per_s": moves / py_s,
        "rust_steps": r_steps,
        "rust_robot_substeps_per_s": r_moves / r_s,
        "ratio": (moves / py_s) / (r_moves / r_s),
    }


def _fleet_rate(env, runs: int, steps: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    obs, mask, _ = env.reset_arrays()
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, mask, _, _ = env.step_arrays(_random(rng, mask))
    return runs * steps / (time.perf_counter() - t0)


def _dispatch_rate(env, runs: int, steps: int) -> float:
    obs, _ = env.reset(seed=1)
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, *_ = env.step(obs["mask"].copy())
    return runs * steps / (time.perf_counter() - t0)


def vector(a) -> dict:
    n = a.vector
    kw = dict(experiment=a.experiment, rvs=a.rvs, seed=a.seed, model=a.model)
    one = _fleet_rate(RobotFleetEnv(**kw), 1, a.steps, a.seed)
    many = _fleet_rate(RobotFleetVecEnv(n, **kw), n, a.steps, a.seed)
    # Dispatch steps are slots (minutes): fewer of them fit in the window.
    d_steps = min(a.steps, 300)
    d_one = _dispatch_rate(DispatchEnv(**kw), 1, d_steps)
    d_many = _dispatch_rate(DispatchVecEnv(n, **kw), n, d_steps)
    return {
        "bench": "vector",
        "runs": n,
        "fleet_steps_per_s_one_run": one,
        "fleet_steps_per_s_vector": many,
        "fleet_ratio": many / one,
        "dispatch_steps_per_s_one_run": d_one,
        "dispatch_steps_per_s_vector": d_many,
        "dispatch_ratio": d_many / d_one,
        "target_ratio": 0.8 * n,
    }


def render(a) -> dict:
    kw = dict(experiment=a.experiment, rvs=a.rvs, seed=a.seed, model=a.model)
    out = {"bench": "render"}
    for mode in (None, "rgb_array"):
        env = RobotFleetEnv(render_mode=mode, **kw)
        rng = np.random.default_rng(a.seed)
        obs, mask, _ = env.reset_arrays()
        t0 = time.perf_counter()
        for _ in range(a.steps):
            obs, mask, _, _ = env.step_arrays(_random(rng, mask))
            frame = env.render()
        out["ms_per_step_" + (mode or "no_render")] = (time.perf_counter() - t0) / a.steps * 1e3
        if frame is not None:
            out["frame_shape"] = list(frame.shape)
    out["ms_per_frame"] = out["ms_per_step_rgb_array"] - out["ms_per_step_no_render"]
    return out


def main() -> None:
    p = argparse.ArgumentParser(prog="python -m urbanhuro.bench")
    p.add_argument("--experiment", default="experiments/quick.toml")
    p.add_argument("--rvs", type=int, default=1000)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--model", default="urbanhuro")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--vector", type=int, default=0, help="runs of the vector forms")
    p.add_argument("--render", action="store_true")
    a = p.parse_args()
    out = vector(a) if a.vector else render(a) if a.render else python_vs_rust(a)
    out.update(experiment=a.experiment, model=a.model, rvs=a.rvs, steps=a.steps,
               cores=os.cpu_count(), python=platform.python_version())
    print(json.dumps(out))


if __name__ == "__main__":
    main()
