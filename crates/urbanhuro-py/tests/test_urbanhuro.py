"""The Python package: PettingZoo's API test on the robot fleet, determinism of reset, the
array face, errors with the CLI's messages, and ``urbanhuro.run`` against the CLI.

The experiments are the package's own copies (``"tiny"``), so the suite runs against an
installed wheel from any folder: ``pytest crates/urbanhuro-py/tests``; ``URBANHURO_BIN`` names
the CLI binary the summary test compares with (default ``target/release/urbanhuro``).
"""

import csv
import io
import os
import subprocess

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import urbanhuro
from urbanhuro._common import toml_value

TINY = "tiny"  # the shipped experiment (inside the package)
SHORT = {"sim.duration_min": 20}


def fleet(**kw):
    return urbanhuro.RobotFleetEnv(TINY, rvs=20, seed=1, set=SHORT, **kw)


def test_pettingzoo_parallel_api():
    parallel_api_test(fleet(), num_cycles=100_000)


def test_truncation_after_max_cycles():
    env = fleet(max_cycles=5)
    env.reset()
    for _ in range(5):
        _, _, term, trunc, _ = env.step({a: urbanhuro.STAY for a in env.agents})
    assert all(trunc.values()) and not any(term.values())
    assert env.agents == []


def run_all(env, seed):
    """Every observation of a run under a seeded random policy that respects the masks."""
    rng = np.random.default_rng(7)
    obs, mask, active = env.reset_arrays(seed=seed)
    seen = [obs.copy()]
    done = False
    total = 0.0
    while not done:
        actions = (rng.random(mask.shape) * mask).argmax(axis=1)
        obs, mask, reward, done = env.step_arrays(actions)
        seen.append(obs.copy())
        total += float(np.abs(reward).sum())
    return seen, total


def test_reset_with_one_seed_gives_identical_observations():
    env = fleet()
    a, ra = run_all(env, 3)
    b, rb = run_all(env, 3)
    assert len(a) == len(b) > 10
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert ra == rb and ra > 0
    c, _ = run_all(env, 4)
    assert len(c) != len(a) or any(not np.array_equal(x, y) for x, y in zip(a, c))


def test_arrays_have_the_documented_layout():
    env = fleet()
    obs, mask, active = env.reset_arrays()
    assert obs.dtype == np.float32 and obs.shape == (20, urbanhuro.N_FEATURES)
    assert mask.shape == (20, urbanhuro.N_ACTIONS) and active.shape == (20,)
    assert (mask[:, urbanhuro.STAY] == 1).all()
    assert (mask[~active, : urbanhuro.STAY] == 0).all()
    with pytest.raises(ValueError, match="actions"):
        env.step_arrays(np.zeros(3, dtype=np.int64))
    with pytest.raises(ValueError, match="not in 0..9"):
        env.step_arrays(np.full(20, 9))


def test_errors_carry_the_cli_messages():
    with pytest.raises(ValueError, match="unknown field `nope`"):
        urbanhuro.RobotFleetEnv(TINY, rvs=5, set={"nope.x": 1})
    with pytest.raises(ValueError, match="unknown model `nope`"):
        urbanhuro.RobotFleetEnv(TINY, rvs=5, model="nope").reset()
    with pytest.raises(ValueError, match="no such experiment file"):
        urbanhuro.run("experiments/missing.toml")


def without_wall(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def test_run_gives_the_cli_summary(tmp_path):
    set_ = {"sim.duration_min": 30, "sweep.models": ["fastd", "urbanhuro"], "sweep.seeds": [1]}
    rows = urbanhuro.run(TINY, out=str(tmp_path / "py"), set=set_, jobs=1)
    assert len(rows) == 4
    binary = os.environ.get("URBANHURO_BIN", "target/release/urbanhuro")
    cmd = [binary, "run", urbanhuro.experiment_path(TINY), "--out", str(tmp_path / "cli"), "-q", "--jobs", "1"]
    for k, v in set_.items():
        cmd += ["--set", f"{k}={toml_value(v)}"]
    subprocess.run(cmd, check=True)
    with open(tmp_path / "cli" / "summary.csv") as f:
        cli = list(csv.DictReader(f))
    assert without_wall(rows) == without_wall(cli)
    with open(tmp_path / "py" / "summary.csv") as f:
        assert without_wall(list(csv.DictReader(f))) == without_wall(cli)
    files = urbanhuro.report(str(tmp_path / "py"))
    assert any(f.endswith("table1.md") for f in files)


def dispatch(**kw):
    return urbanhuro.DispatchEnv(TINY, rvs=20, seed=1, max_pairs=64, set={"sim.duration_min": 30}, **kw)




def test_dispatch_is_deterministic_and_picking_pays():
    def total(pick):
        env = dispatch()
        obs, info = env.reset(seed=2)
        first = obs["pairs"].copy()
        done, revenue = False, 0.0
        while not done:
            obs, r, done, _, info = env.step(pick(obs))
            revenue += r
        return first, revenue

    greedy = lambda obs: obs["mask"].copy()
    a, ra = total(greedy)
    b, rb = total(greedy)
    assert np.array_equal(a, b) and ra == rb
    _, none = total(lambda obs: np.zeros_like(obs["mask"]))
    assert ra > none
