"""The training examples of ``examples/python/`` run end to end on a tiny budget, where their
libraries are installed (torch; stable-baselines3 and sb3-contrib); elsewhere they skip (CI does
not install PyTorch: docs/results/python-training.md has the full runs)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[3] / "examples" / "python"


def run(script, *args):
    out = subprocess.run([sys.executable, str(EXAMPLES / script), *args], check=True,
                         capture_output=True, text=True).stdout
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def test_cleanrl_dqn_fleet_trains_and_reports():
    pytest.importorskip("torch")
    rows = run("cleanrl_dqn_fleet.py", "--minutes", "0.05", "--eval-seeds", "101-101")
    assert [r["policy"] for r in rows] == ["cleanrl-dqn", "random", "dsrqn (shipped, Rust)"]
    assert rows[0]["train_steps"] > 0 and all(r["rv_coverage_cells"] > 0 for r in rows)


def test_maskable_ppo_dispatch_trains_and_reports():
    pytest.importorskip("torch")
    pytest.importorskip("sb3_contrib")
    rows = run("sb3_maskable_ppo_dispatch.py", "--timesteps", "256", "--eval-seeds", "101-101")
    assert [r["policy"] for r in rows] == ["maskable-ppo", "random", "ksubmr (shipped, Rust)"]
    assert all(r["delivered_on_time"] > 0 for r in rows)
