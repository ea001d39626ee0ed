"""``python -m urbanhuro.bench``: throughput of the Python environments, one JSON object.

* default: robot sub-steps per second at 1,000 robots with random allowed actions, stepped from
  Python through ``RobotFleetEnv.step_arrays`` and the same run driven from Rust
  (``_core.drive_random``), side by side.
* ``--vector N``: steps per second of one run at a time and of a :class:`RobotFleetVecEnv` of
  ``N`` runs (all runs' steps counted), and the same for :class:`DispatchEnv` /
  :class:`DispatchVecEnv` (picking every candidate), in alternating blocks. The vector form
  plays seeds ``seed .. seed + N - 1``; so does the one-run side, as ``N`` single environments
  stepped one after another (seeds differ in load, so one seed alone is not the baseline).
  ``ratio`` is the vector form's steps a second over one run's, in the step calls (the target is
  at least ``0.8 N`` on ``N`` cores); ``ratio_with_policy`` counts the random policy's Python
  time too. One run uses the process's thread pool (``RAYON_NUM_THREADS``); each of the vector
  form's runs its share of the cores.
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


def _interleaved(one_steps, many_step, runs: int, steps: int, block: int = 50) -> dict:
    """Steps per second of one run at a time (``one_steps``: one stepper per seed of the vector
    form, stepped in turn) and of the vector form, measured in alternating blocks of ``block``
    steps so that both see the same host (timings on a shared machine drift by 2x within
    seconds). ``env``: the step calls alone; ``loop``: with the random policy, which runs in
    Python between steps. ``ratio_median``: the median over blocks. ``lockstep_ceiling``: the
    ratio the vector form would reach on ``runs`` cores with nothing lost but waiting, each step,
    for its slowest run: the single runs' step times summed over the longest of them, step by
    step (steps vary in cost: a slot with many orders, a busy sub-step)."""
    t = {"one_env": 0.0, "one_loop": 0.0, "many_env": 0.0, "many_loop": 0.0}
    ratios, per_step = [], []
    done = 0
    while done < steps:
        n = min(block, steps - done)
        singles = [step(n) for step in one_steps]
        one = (sum(s[0] for s in singles), sum(s[1] for s in singles))
        per_step.append(np.array([s[2] for s in singles]))
        many = many_step(n)
        for k, v in (("one", one), ("many", many)):
            t[k + "_env"] += v[0]
            t[k + "_loop"] += v[1]
        ratios.append(one[0] / many[0])
        done += n
    per_step = np.concatenate(per_step, axis=1)
    return {
        "lockstep_ceiling": float(per_step.sum() / per_step.max(axis=0).sum()),
        "steps_per_s_one_run": runs * steps / t["one_env"],
        "steps_per_s_vector": runs * steps / t["many_env"],
        "ratio": t["one_env"] / t["many_env"],
        "ratio_median": float(np.median(ratios)),
        "ratio_with_policy": t["one_loop"] / t["many_loop"],
    }


def _stepper(step, mask, seed: int):
    """``n -> (seconds in step calls, seconds with the policy, seconds of each step call)`` for
    ``n`` steps of ``step`` (``actions -> mask``) from ``mask``, with a uniformly random allowed
    action per robot."""
    rng = np.random.default_rng(seed)
    state = {"mask": mask}

    def run(n: int):
        each, t0 = [], time.perf_counter()
        for _ in range(n):
            a = _random(rng, state["mask"])
            t = time.perf_counter()
            state["mask"] = step(a)
            each.append(time.perf_counter() - t)
        return sum(each), time.perf_counter() - t0, each

    return run


def _fleet_stepper(env, seed: int):
    _, mask, _ = env.reset_arrays()
    return _stepper(lambda a: env.step_arrays(a)[1], mask, seed)


def _dispatch_stepper(env, seed: int):
    obs, _ = env.reset(seed=seed)
    state = {"obs": obs}

    def step(_):
        state["obs"] = env.step(state["obs"]["mask"].copy())[0]
        return state["obs"]["mask"]

    return _stepper(step, obs["mask"], seed)


def vector(a) -> dict:
    n = a.vector
    kw = dict(experiment=a.experiment, rvs=a.rvs, model=a.model)
    seeds = range(a.seed, a.seed + n)
    fleet = _interleaved([_fleet_stepper(RobotFleetEnv(seed=s, **kw), s) for s in seeds],
                         _fleet_stepper(RobotFleetVecEnv(n, seed=a.seed, **kw), a.seed), n,
                         a.steps)
    # Dispatch steps are slots (minutes): fewer of them fit in the window.
    dispatch = _interleaved([_dispatch_stepper(DispatchEnv(**kw), s) for s in seeds],
                            _dispatch_stepper(DispatchVecEnv(n, **kw), a.seed), n,
                            min(a.steps, 300), block=10)
    out = {"bench": "vector", "runs": n, "target_ratio": 0.8 * n,
           "rayon_num_threads": os.environ.get("RAYON_NUM_THREADS")}
    for name, r in (("fleet", fleet), ("dispatch", dispatch)):
        out.update({f"{name}_{k}": v for k, v in r.items()})
    return out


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
