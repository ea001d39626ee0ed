"""UrbanHuRo (ICRA 2026) from Python.

* :class:`RobotFleetEnv`: the robot fleet of one simulated day as a PettingZoo ``ParallelEnv``,
  one agent per robot, one step per sub-step of robot moves, the configured model's dispatch
  layer running inside (see ``crates/urbanhuro-experiment/src/fleet_env.rs``). Its
  :meth:`RobotFleetEnv.step_arrays` steps the whole fleet with one numpy array;
  :class:`RobotFleetVecEnv` steps several runs side by side.
* :class:`DispatchEnv`: the dispatch layer as a Gymnasium ``Env`` (``gymnasium.make(
  "urbanhuro/Dispatch-v0", ...)``): one step per slot, the slot's KSubMR candidate (order,
  agent) pairs in, the picked pairs out (see ``crates/urbanhuro-experiment/src/dispatch_env.rs``);
  :class:`DispatchVecEnv` is its Gymnasium ``VectorEnv`` (``gymnasium.make_vec(...,
  vectorization_mode="vector_entry_point")``).
* Both render ``rgb_array`` frames of the city (``render_mode="rgb_array"``).
* :func:`run` and :func:`report`: ``urbanhuro run`` and ``urbanhuro report`` of the CLI.

Experiments are paths or the names of the shipped ones (``"quick"``, ``"tiny"``, ...: the
repository's ``experiments/``, inside the package). Errors are ``ValueError`` with the CLI's
message (an unknown key names the key).
"""

from __future__ import annotations

import csv
import io
import os
from typing import Any, List, Mapping, Optional

import gymnasium

from . import _core
from ._common import overrides as _overrides
from ._data import DATA, experiment_path
from .dispatch import DispatchEnv, DispatchVecEnv
from .fleet import (FEATURE_HIGH, FEATURE_LOW, N_ACTIONS, N_FEATURES, STAY, RobotFleetEnv,
                    RobotFleetVecEnv)

__all__ = [
    "RobotFleetEnv", "RobotFleetVecEnv", "DispatchEnv", "DispatchVecEnv", "run", "report",
    "experiment_path", "DATA", "N_FEATURES", "N_ACTIONS", "STAY", "FEATURE_LOW", "FEATURE_HIGH",
]

#: Gymnasium's name of :class:`DispatchEnv`.
DISPATCH_ID = "urbanhuro/Dispatch-v0"

if DISPATCH_ID not in gymnasium.registry:
    gymnasium.register(
        id=DISPATCH_ID,
        entry_point="urbanhuro.dispatch:DispatchEnv",
        vector_entry_point="urbanhuro.dispatch:DispatchVecEnv",
    )


def run(
    experiment: str,
    out: Optional[str] = None,
    set: Optional[Mapping[str, Any]] = None,
    jobs: Optional[int] = None,
    as_frame: bool = False,
):
    """Runs a sweep like ``urbanhuro run`` (records written into ``out`` when given) and returns
    ``summary.csv`` as a list of dicts (values as in the file: strings), or as a pandas
    DataFrame with ``as_frame=True``."""
    text = _core.run(experiment_path(experiment), None if out is None else os.fspath(out),
                     _overrides(set), jobs)
    if as_frame:
        import pandas as pd

        return pd.read_csv(io.StringIO(text))
    return list(csv.DictReader(io.StringIO(text)))


def report(run_dir: str) -> List[str]:
    """Rebuilds Table I and every plot of a run directory; returns the files written."""
    return _core.report(os.fspath(run_dir))
