"""The robot fleet as a PettingZoo ``ParallelEnv`` (:class:`RobotFleetEnv`) and several runs of
it side by side (:class:`RobotFleetVecEnv`); see ``crates/urbanhuro-experiment/src/fleet_env.rs``
for the step, the state and the rewards (paper Sec. III-B.3, Eq. 2)."""

from __future__ import annotations

import functools
import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from . import _core
from ._common import RENDER_SIZE, frame_px, overrides, to_frame
from ._data import experiment_path

#: Length of a robot's state vector (DSRQN's features).
N_FEATURES: int = _core.N_FEATURES
#: Actions per robot: the moves N, NE, E, SE, S, SW, W, NW, then stay.
N_ACTIONS: int = _core.N_ACTIONS
#: The stay action.
STAY: int = N_ACTIONS - 1
#: Each feature's range (DSRQN's layout; ``features::feature_bounds`` in the Rust core).
FEATURE_LOW = np.asarray(_core.FEATURE_LOW, dtype=np.float32)
FEATURE_HIGH = np.asarray(_core.FEATURE_HIGH, dtype=np.float32)


def _arrays(core, raw):
    """One step of one run as ``(obs [n, F], mask [n, 9], active [n], reward [n], minute, done,
    frame)``: read-only views of the run's own buffers."""
    obs_b, mask_b, active_b, reward_b, minute, done, frame = raw
    n = core.robots
    return (
        np.frombuffer(obs_b, dtype="<f4").reshape(n, core.features),
        np.frombuffer(mask_b, dtype=np.int8).reshape(n, N_ACTIONS),
        np.frombuffer(active_b, dtype=np.bool_),
        np.frombuffer(reward_b, dtype="<f4"),
        minute,
        bool(done),
        to_frame(frame),
    )


def _action_bytes(actions, n: int) -> bytes:
    a = np.ascontiguousarray(actions, dtype="<i8").reshape(-1)
    if a.shape[0] != n:
        raise ValueError(f"{a.shape[0]} actions for {n} robots")
    return a.tobytes()


class RobotFleetEnv(ParallelEnv):
    """The robots of one run as PettingZoo agents ``robot_0 .. robot_{n-1}``.

    Observation of a robot: ``{"observation": float32[F], "action_mask": int8[9]}``, ``F`` =
    ``N_FEATURES`` (71, DSRQN's state, the shipped networks' input; each value within
    ``FEATURE_LOW``/``FEATURE_HIGH``); actions ``Discrete(9)``: the 8 moves, then stay (always
    allowed). A robot that is not awaiting a move in this sub-step (serving a stop, or not its
    sub-step) has only stay allowed and its action is ignored; ``infos[agent]["active"]`` says
    which. Rewards are the paper's Eq. 2 per robot (``r_reg + r_nbr`` of its moves, minus
    ``r_pen``). Every robot terminates when the simulated window ends; with ``max_cycles`` set,
    all are truncated after that many steps. ``reset(seed=s)`` is deterministic: one seed, one
    run. ``render_mode="rgb_array"``: :meth:`render` returns the city at the current step
    (``[h, w, 3]`` uint8, at most ``render_size`` pixels a side; the replay page's colours).

    ``experiment`` is a path, or the name of a shipped experiment (``"quick"``, ``"tiny"``).
    """

    metadata = {"name": "urbanhuro_robot_fleet_v0", "render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        experiment: str = "experiments/quick.toml",
        rvs: int = 1000,
        seed: int = 1,
        model: str = "urbanhuro",
        set: Optional[Mapping[str, Any]] = None,
        max_cycles: Optional[int] = None,
        render_mode: Optional[str] = None,
        render_size: int = RENDER_SIZE,
    ):
        px = frame_px(render_mode, render_size, self.metadata["render_modes"])
        self.render_mode = render_mode
        self._core = _core.FleetCore(experiment_path(experiment), model, int(rvs),
                                     overrides(set), 1, px)
        self._seed = int(seed)
        self.max_cycles = max_cycles
        self.possible_agents = [f"robot_{i}" for i in range(int(rvs))]
        self.agents: List[str] = []
        self._cycles = 0
        self._last: Optional[Tuple[np.ndarray, ...]] = None
        self._frame: Optional[np.ndarray] = None
        self.minute: Optional[int] = None

    @property
    def n_features(self) -> int:
        """Values in a robot's observation (``N_FEATURES``, 71)."""
        return self._core.features

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Space:
        return spaces.Dict(
            {
                "observation": spaces.Box(FEATURE_LOW, FEATURE_HIGH, dtype=np.float32),
                "action_mask": spaces.MultiBinary(N_ACTIONS),
            }
        )

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Space:
        return spaces.Discrete(N_ACTIONS)

    # -- the array face ------------------------------------------------------------------

    def _take(self, raw):
        obs, mask, active, reward, minute, done, frame = _arrays(self._core, raw)
        self.minute = minute
        self._frame = frame
        self._last = (obs, mask, active, reward)
        return obs, mask, active, reward, done

    def reset_arrays(self, seed: Optional[int] = None):
        """Starts a fresh run; returns ``(obs [n, F] float32, mask [n, 9] int8, active [n] bool)``
        (read-only views of the run's own buffers)."""
        if seed is not None:
            self._seed = int(seed)
        self._cycles = 0
        obs, mask, active, _, _ = self._take(self._core.reset([0], [self._seed])[0])
        self.agents = self.possible_agents[:]
        return obs, mask, active

    def step_arrays(self, actions: np.ndarray):
        """Steps the whole fleet with one action per robot (int array of length n); returns
        ``(obs, mask, reward [n] float32, done)`` without per-agent dicts."""
        raw = self._core.step([0], [_action_bytes(actions, self._core.robots)])[0]
        obs, mask, active, reward, done = self._take(raw)
        self._cycles += 1
        return obs, mask, reward, done

    @property
    def active(self) -> Optional[np.ndarray]:
        """Which robots await a move at the current step."""
        return None if self._last is None else self._last[2]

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

    def render(self) -> Optional[np.ndarray]:
        """The city at the current step (``render_mode="rgb_array"``), else None."""
        return self._frame

    def close(self):
        pass

    def metrics(self) -> Optional[Dict[str, Any]]:
        """The ended run's headline metrics (None while it runs)."""
        return self._core.metrics(0)


class RobotFleetVecEnv:
    """``num_runs`` runs of the robot fleet stepped side by side in one process (each run on its
    own thread, the GIL released while they move): the array face of :class:`RobotFleetEnv`
    with a leading run axis.

    Run ``i`` plays seeds ``seed + i``, ``seed + i + num_runs``, ``seed + i + 2 num_runs``, ...:
    when its window ends, the step returns ``done[i] = True`` with the last rewards, and the next
    step starts its next seed (its actions are ignored) and returns that run's first
    observation. Every run is exactly the :class:`RobotFleetEnv` of its seed.
    """

    metadata = RobotFleetEnv.metadata

    def __init__(
        self,
        num_runs: int,
        experiment: str = "experiments/quick.toml",
        rvs: int = 1000,
        seed: int = 1,
        model: str = "urbanhuro",
        set: Optional[Mapping[str, Any]] = None,
        render_mode: Optional[str] = None,
        render_size: int = RENDER_SIZE,
    ):
        self.num_runs = int(num_runs)
        px = frame_px(render_mode, render_size, self.metadata["render_modes"])
        self.render_mode = render_mode
        self._core = _core.FleetCore(experiment_path(experiment), model, int(rvs),
                                     overrides(set), self.num_runs, px)
        self.rvs = int(rvs)
        self._seed = int(seed)
        self._episode = np.zeros(self.num_runs, dtype=np.int64)
        self._done = np.zeros(self.num_runs, dtype=bool)
        self._frames: List[Optional[np.ndarray]] = [None] * self.num_runs
        n, f = self.rvs, _core.N_FEATURES
        self.obs = np.zeros((self.num_runs, n, f), dtype=np.float32)
        self.mask = np.zeros((self.num_runs, n, N_ACTIONS), dtype=np.int8)
        self.active = np.zeros((self.num_runs, n), dtype=bool)
        self.reward = np.zeros((self.num_runs, n), dtype=np.float32)
        self.minute = np.zeros(self.num_runs, dtype=np.int64)

    def seed_of(self, run: int) -> int:
        """The seed run ``run`` plays now."""
        return self._seed + run + int(self._episode[run]) * self.num_runs

    def _put(self, at: Sequence[int], raws) -> None:
        for i, raw in zip(at, raws):
            obs, mask, active, reward, minute, done, frame = _arrays(self._core, raw)
            self.obs[i], self.mask[i], self.active[i], self.reward[i] = obs, mask, active, reward
            self.minute[i] = minute
            self._done[i] = done
            self._frames[i] = frame

    def reset_arrays(self, seed: Optional[int] = None):
        """Starts every run afresh; returns ``(obs [R, n, F], mask [R, n, 9], active [R, n])``."""
        if seed is not None:
            self._seed = int(seed)
        self._episode[:] = 0
        at = list(range(self.num_runs))
        self._put(at, self._core.reset(at, [self.seed_of(i) for i in at]))
        return self.obs, self.mask, self.active

    def step_arrays(self, actions: np.ndarray):
        """One step of every run (``actions [R, n]``); returns ``(obs, mask, reward [R, n],
        done [R])``. A run that ended at the previous step starts its next seed instead."""
        actions = np.asarray(actions).reshape(self.num_runs, self.rvs)
        restart = [i for i in range(self.num_runs) if self._done[i]]
        step = [i for i in range(self.num_runs) if not self._done[i]]
        for i in restart:
            self._episode[i] += 1
        if restart:
            self._put(restart, self._core.reset(restart, [self.seed_of(i) for i in restart]))
            self.reward[restart] = 0.0
        if step:
            raws = self._core.step(step, [_action_bytes(actions[i], self.rvs) for i in step])
            self._put(step, raws)
        done = np.zeros(self.num_runs, dtype=bool)
        done[step] = self._done[step]
        return self.obs, self.mask, self.reward, done

    def render(self) -> Tuple[Optional[np.ndarray], ...]:
        """Each run's frame at the current step (``render_mode="rgb_array"``)."""
        return tuple(self._frames)

    def metrics(self, run: int) -> Optional[Dict[str, Any]]:
        """Run ``run``'s headline metrics once its window has ended (None while it runs)."""
        return self._core.metrics(run)

    def close(self):
        pass
