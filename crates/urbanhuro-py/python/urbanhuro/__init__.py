"""UrbanHuRo (ICRA 2026) from Python.

* :class:`RobotFleetEnv`: the robot fleet of one simulated day as a PettingZoo ``ParallelEnv``,
  one agent per robot, one step per sub-step of robot moves, the configured model's dispatch
  layer running inside (see ``crates/urbanhuro-experiment/src/fleet_env.rs``). Its
  :meth:`RobotFleetEnv.step_arrays` steps the whole fleet with one numpy array.
* :class:`DispatchEnv`: the dispatch layer as a Gymnasium ``Env``: one step per slot, the
  slot's KSubMR candidate (order, agent) pairs in, the picked pairs out (see
  ``crates/urbanhuro-experiment/src/dispatch_env.rs``).
* :func:`run` and :func:`report`: ``urbanhuro run`` and ``urbanhuro report`` of the CLI.

Errors are ``ValueError`` with the CLI's message (an unknown key names the key).
"""

from __future__ import annotations

import csv
import functools
import io
import os
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np
import gymnasium
from gymnasium import spaces
from pettingzoo import ParallelEnv

from . import _core

__all__ = ["RobotFleetEnv", "DispatchEnv", "run", "report", "N_FEATURES", "N_ACTIONS", "STAY"]

#: Length of a robot's state vector (DSRQN's features).
N_FEATURES: int = _core.N_FEATURES
#: Actions per robot: the moves N, NE, E, SE, S, SW, W, NW, then stay.
N_ACTIONS: int = _core.N_ACTIONS
#: The stay action.
STAY: int = N_ACTIONS - 1


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ValueError(f"cannot pass {v!r} as a configuration value")


def _overrides(set: Optional[Mapping[str, Any]]) -> List[str]:
    """``{"sim.duration_min": 120}`` as the CLI's ``--set sim.duration_min=120``."""
    return [f"{k}={_toml_value(v)}" for k, v in (set or {}).items()]


class RobotFleetEnv(ParallelEnv):
    """The robots of one run as PettingZoo agents ``robot_0 .. robot_{n-1}``.

    Observation of a robot: ``{"observation": float32[F], "action_mask": int8[9]}``, ``F`` =
    ``env.n_features`` = ``N_FEATURES`` (71, DSRQN's state, the shipped networks' input);
    actions ``Discrete(9)``: the 8 moves, then stay (always allowed). A robot that is not
    awaiting a move in this sub-step (serving a stop, or not its sub-step) has only stay
    allowed and its action is ignored; ``infos[agent]["active"]`` says which. Rewards are the
    paper's Eq. 2 per robot (``r_reg + r_nbr`` of its moves, minus ``r_pen``). Every robot
    terminates when the simulated window ends; with ``max_cycles`` set, all are truncated after
    that many steps. ``reset(seed=s)`` is deterministic: one seed, one run.
    """

    metadata = {"name": "urbanhuro_robot_fleet_v0", "render_modes": []}

    def __init__(
        self,
        experiment: str = "experiments/quick.toml",
        rvs: int = 1000,
        seed: int = 1,
        model: str = "urbanhuro",
        set: Optional[Mapping[str, Any]] = None,
        max_cycles: Optional[int] = None,
    ):
        self._core = _core.FleetCore(os.fspath(experiment), model, int(rvs), _overrides(set))
        self._seed = int(seed)
        self.max_cycles = max_cycles
        self.possible_agents = [f"robot_{i}" for i in range(int(rvs))]
        self.agents: List[str] = []
        self._cycles = 0
        self._last: Optional[Tuple[np.ndarray, ...]] = None
        self.minute: Optional[int] = None

    @property
    def n_features(self) -> int:
        """Values in a robot's observation (``N_FEATURES``, 71)."""
        return self._core.features

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Space:
        return spaces.Dict(
            {
                "observation": spaces.Box(-np.inf, np.inf, (self.n_features,), np.float32),
                "action_mask": spaces.MultiBinary(N_ACTIONS),
            }
        )

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Space:
        return spaces.Discrete(N_ACTIONS)

    # -- the array face ------------------------------------------------------------------

    def _arrays(self, raw) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
        obs_b, mask_b, active_b, reward_b, minute, done = raw
        n = self._core.robots
        obs = np.frombuffer(obs_b, dtype="<f4").reshape(n, self.n_features)
        mask = np.frombuffer(mask_b, dtype=np.int8).reshape(n, N_ACTIONS)
        active = np.frombuffer(active_b, dtype=np.bool_)
        reward = np.frombuffer(reward_b, dtype="<f4")
        self.minute = minute
        self._last = (obs, mask, active, reward)
        return obs, mask, active, reward, done

    def reset_arrays(self, seed: Optional[int] = None):
        """Starts a fresh run; returns ``(obs [n, F] float32, mask [n, 9] int8, active [n] bool)``
        (read-only views of the run's own buffers)."""
        if seed is not None:
            self._seed = int(seed)
        self._cycles = 0
        obs, mask, active, _, _ = self._arrays(self._core.reset(self._seed))
        self.agents = self.possible_agents[:]
        return obs, mask, active

    def step_arrays(self, actions: np.ndarray):
        """Steps the whole fleet with one action per robot (int array of length n); returns
        ``(obs, mask, reward [n] float32, done)`` without per-agent dicts."""
        a = np.ascontiguousarray(actions, dtype="<i8")
        obs, mask, active, reward, done = self._arrays(self._core.step(a.tobytes()))
        self._cycles += 1
        return obs, mask, reward, done

    # -- the PettingZoo face -------------------------------------------------------------

    def _dicts(self, obs, mask, active):
        o = {
            a: {"observation": obs[i], "action_mask": mask[i]}
            for i, a in enumerate(self.possible_agents)
        }
        infos = {a: {"active": bool(active[i])} for i, a in enumerate(self.possible_agents)}
        return o, infos

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        obs, mask, active = self.reset_arrays(seed)
        return self._dicts(obs, mask, active)

    def step(self, actions: Dict[str, int]):
        if not self.agents:
            raise ValueError("the run has ended: call reset()")
        a = np.full(len(self.possible_agents), STAY, dtype=np.int64)
        for agent, act in actions.items():
            a[int(agent.rsplit("_", 1)[1])] = int(act)
        obs, mask, reward, done = self.step_arrays(a)
        active = self._last[2]
        o, infos = self._dicts(obs, mask, active)
        truncated = self.max_cycles is not None and self._cycles >= self.max_cycles and not done
        rewards = {ag: float(reward[i]) for i, ag in enumerate(self.possible_agents)}
        terms = {ag: bool(done) for ag in self.possible_agents}
        truncs = {ag: bool(truncated) for ag in self.possible_agents}
        if done or truncated:
            self.agents = []
        return o, rewards, terms, truncs, infos

    def metrics(self) -> Optional[Dict[str, Any]]:
        """The ended run's headline metrics (None while it runs)."""
        return self._core.metrics()


class DispatchEnv(gymnasium.Env):
    """The dispatch layer of one run as a Gymnasium environment; robots follow ``model``'s
    router (its sensing values are the pairs' ``v_s``).

    Observation: ``{"pairs": float32[max_pairs, 5], "mask": int8[max_pairs]}``, one row per
    candidate (order, agent) pair of the slot, best first by Eq. 5's ``r_d + lambda * v_s``:
    ``[r_d, v_s, is_robot, agent's spare capacity, minutes to the order's deadline]``; rows
    past the candidates are zero with mask 0. Action: ``MultiBinary(max_pairs)``, 1 = assign
    that pair; rows with mask 0 are ignored; the simulator rejects a second pick of one order
    or one over an agent's capacity. Reward: Eq. 1 rewards of the orders delivered since the
    previous step. ``info``: ``minute``, ``overdue`` (orders whose deadline passed since),
    ``candidates``. The episode terminates when the simulated window ends.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        experiment: str = "experiments/quick.toml",
        rvs: int = 1000,
        seed: int = 1,
        model: str = "urbanhuro",
        max_pairs: int = 512,
        set: Optional[Mapping[str, Any]] = None,
    ):
        super().__init__()
        self._core = _core.DispatchCore(os.fspath(experiment), model, int(rvs), int(max_pairs),
                                        _overrides(set))
        self._seed = int(seed)
        self.max_pairs = int(max_pairs)
        f = self._core.pair_features
        self.observation_space = spaces.Dict(
            {
                "pairs": spaces.Box(-np.inf, np.inf, (self.max_pairs, f), np.float32),
                "mask": spaces.MultiBinary(self.max_pairs),
            }
        )
        self.action_space = spaces.MultiBinary(self.max_pairs)
        self._len = 0

    def _out(self, raw):
        pairs_b, mask_b, n, reward, overdue, minute, done = raw
        f = self._core.pair_features
        obs = {
            "pairs": np.frombuffer(pairs_b, dtype="<f4").reshape(self.max_pairs, f),
            "mask": np.frombuffer(mask_b, dtype=np.int8),
        }
        self._len = n
        info = {"minute": minute, "overdue": overdue, "candidates": n}
        return obs, float(reward), bool(done), info

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is not None:
            self._seed = int(seed)
        obs, _, _, info = self._out(self._core.reset(self._seed))
        return obs, info

    def step(self, action):
        a = np.asarray(action).reshape(-1)[: self._len]
        picks = [int(i) for i in np.flatnonzero(a)]
        obs, reward, done, info = self._out(self._core.step(picks))
        return obs, reward, done, False, info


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
    text = _core.run(os.fspath(experiment), None if out is None else os.fspath(out),
                     _overrides(set), jobs)
    if as_frame:
        import pandas as pd

        return pd.read_csv(io.StringIO(text))
    return list(csv.DictReader(io.StringIO(text)))


def report(run_dir: str) -> List[str]:
    """Rebuilds Table I and every plot of a run directory; returns the files written."""
    return _core.report(os.fspath(run_dir))
