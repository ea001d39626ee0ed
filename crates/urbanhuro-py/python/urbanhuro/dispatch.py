"""The dispatch layer as a Gymnasium ``Env`` (:class:`DispatchEnv`, registered as
``urbanhuro/Dispatch-v0``) and its vector form (:class:`DispatchVecEnv`, Gymnasium's
``VectorEnv``); see ``crates/urbanhuro-experiment/src/dispatch_env.rs`` for the candidates
(KSubMR's own, Sec. III-B.2, Eq. 5) and the rewards (Eq. 1)."""

from __future__ import annotations

from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core
from ._common import RENDER_SIZE, frame_px, overrides, to_frame
from ._data import experiment_path

_INF = np.float32(np.inf)
#: Ranges of a pair's values ``[r_d, v_s, is_robot, spare capacity, minutes to the deadline]``.
PAIR_LOW = np.array([-_INF, -_INF, 0, 0, -_INF], dtype=np.float32)
PAIR_HIGH = np.array([_INF, _INF, 1, _INF, _INF], dtype=np.float32)


def _spaces(max_pairs: int) -> Tuple[spaces.Dict, spaces.MultiBinary]:
    obs = spaces.Dict(
        {
            "pairs": spaces.Box(
                np.tile(PAIR_LOW, (max_pairs, 1)), np.tile(PAIR_HIGH, (max_pairs, 1)),
                dtype=np.float32,
            ),
            "mask": spaces.MultiBinary(max_pairs),
        }
    )
    return obs, spaces.MultiBinary(max_pairs)


def _unpack(core, max_pairs: int, raw):
    """One step of one run: ``(obs, reward, done, info, frame)``."""
    pairs_b, mask_b, n, reward, overdue, minute, done, frame = raw
    obs = {
        "pairs": np.frombuffer(pairs_b, dtype="<f4").reshape(max_pairs, core.pair_features),
        "mask": np.frombuffer(mask_b, dtype=np.int8),
    }
    info = {"minute": minute, "overdue": overdue, "candidates": n}
    return obs, float(reward), bool(done), info, to_frame(frame)


def _picks(action, n: int):
    a = np.asarray(action).reshape(-1)[:n]
    return [int(i) for i in np.flatnonzero(a)]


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
    ``candidates``. The episode terminates when the simulated window ends. :meth:`action_masks`
    gives sb3-contrib's ``MaskablePPO`` the allowed values of each row (mask 0: only 0).
    ``render_mode="rgb_array"``: :meth:`render` returns the city at the current slot.

    ``experiment`` is a path, or the name of a shipped experiment (``"quick"``, ``"tiny"``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        experiment: str = "experiments/quick.toml",
        rvs: int = 1000,
        seed: int = 1,
        model: str = "urbanhuro",
        max_pairs: int = 512,
        set: Optional[Mapping[str, Any]] = None,
        render_mode: Optional[str] = None,
        render_size: int = RENDER_SIZE,
    ):
        super().__init__()
        px = frame_px(render_mode, render_size, self.metadata["render_modes"])
        self.render_mode = render_mode
        self._core = _core.DispatchCore(experiment_path(experiment), model, int(rvs),
                                        int(max_pairs), overrides(set), 1, px)
        self._seed = int(seed)
        self.max_pairs = int(max_pairs)
        self.observation_space, self.action_space = _spaces(self.max_pairs)
        self._len = 0
        self._obs: Optional[Dict[str, np.ndarray]] = None
        self._frame: Optional[np.ndarray] = None

    def _take(self, raw):
        obs, reward, done, info, frame = _unpack(self._core, self.max_pairs, raw)
        self._len = info["candidates"]
        self._obs = obs
        self._frame = frame
        return obs, reward, done, info

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is not None:
            self._seed = int(seed)
        obs, _, _, info = self._take(self._core.reset([0], [self._seed])[0])
        return obs, info

    def step(self, action):
        obs, reward, done, info = self._take(self._core.step([0], [_picks(action, self._len)])[0])
        return obs, reward, done, False, info

    def action_masks(self) -> np.ndarray:
        """Allowed values per row, ``[max_pairs * 2]`` bools (``[0 allowed, 1 allowed]`` per
        row): sb3-contrib's mask layout for a ``MultiBinary`` action."""
        m = np.ones((self.max_pairs, 2), dtype=bool)
        if self._obs is not None:
            m[:, 1] = self._obs["mask"] == 1
        return m.reshape(-1)

    def render(self) -> Optional[np.ndarray]:
        """The city at the current slot (``render_mode="rgb_array"``), else None."""
        return self._frame

    def metrics(self) -> Optional[Dict[str, Any]]:
        """The ended run's headline metrics (None while it runs)."""
        return self._core.metrics(0)


class DispatchVecEnv(VectorEnv):
    """``num_envs`` runs of :class:`DispatchEnv` as one Gymnasium ``VectorEnv``, stepped side by
    side in one process (each run on its own thread, the GIL released while they move).

    Autoreset is Gymnasium's next-step mode: the step after a run terminates resets it (its
    action ignored, reward 0). Run ``i`` plays seeds ``seed + i``, ``seed + i + num_envs``, ...
    (``reset(seed=s)`` restarts the sequence at ``s``). ``info`` holds ``minute``, ``overdue``
    and ``candidates`` arrays (with Gymnasium's ``_key`` masks).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10,
                "autoreset_mode": gymnasium.vector.AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        experiment: str = "experiments/quick.toml",
        rvs: int = 1000,
        seed: int = 1,
        model: str = "urbanhuro",
        max_pairs: int = 512,
        set: Optional[Mapping[str, Any]] = None,
        render_mode: Optional[str] = None,
        render_size: int = RENDER_SIZE,
    ):
        self.num_envs = int(num_envs)
        px = frame_px(render_mode, render_size, self.metadata["render_modes"])
        self.render_mode = render_mode
        self._core = _core.DispatchCore(experiment_path(experiment), model, int(rvs),
                                        int(max_pairs), overrides(set), self.num_envs, px)
        self.max_pairs = int(max_pairs)
        self.single_observation_space, self.single_action_space = _spaces(self.max_pairs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._seed = int(seed)
        self._episode = np.zeros(self.num_envs, dtype=np.int64)
        self._ended = np.zeros(self.num_envs, dtype=bool)
        self._len = np.zeros(self.num_envs, dtype=np.int64)
        self._pairs = np.zeros((self.num_envs, self.max_pairs, 5), dtype=np.float32)
        self._mask = np.zeros((self.num_envs, self.max_pairs), dtype=np.int8)
        self._info = {k: np.zeros(self.num_envs, dtype=np.int64)
                      for k in ("minute", "overdue", "candidates")}
        self._frames = [None] * self.num_envs

    def seed_of(self, env: int) -> int:
        """The seed run ``env`` plays now."""
        return self._seed + env + int(self._episode[env]) * self.num_envs

    def _put(self, at: Sequence[int], raws):
        rewards = np.zeros(len(at))
        for j, (i, raw) in enumerate(zip(at, raws)):
            obs, reward, done, info, frame = _unpack(self._core, self.max_pairs, raw)
            self._pairs[i], self._mask[i] = obs["pairs"], obs["mask"]
            self._len[i] = info["candidates"]
            for k in self._info:
                self._info[k][i] = info[k]
            self._ended[i] = done
            self._frames[i] = frame
            rewards[j] = reward
        return rewards

    def _obs(self):
        return {"pairs": self._pairs.copy(), "mask": self._mask.copy()}

    def _infos(self):
        out: Dict[str, Any] = {k: v.copy() for k, v in self._info.items()}
        for k in self._info:
            out["_" + k] = np.ones(self.num_envs, dtype=bool)
        return out

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        if seed is not None:
            self._seed = int(seed)
        self._episode[:] = 0
        at = list(range(self.num_envs))
        self._put(at, self._core.reset(at, [self.seed_of(i) for i in at]))
        return self._obs(), self._infos()

    def step(self, actions):
        actions = np.asarray(actions).reshape(self.num_envs, self.max_pairs)
        restart = [i for i in range(self.num_envs) if self._ended[i]]
        step = [i for i in range(self.num_envs) if not self._ended[i]]
        rewards = np.zeros(self.num_envs)
        for i in restart:
            self._episode[i] += 1
        if restart:
            self._put(restart, self._core.reset(restart, [self.seed_of(i) for i in restart]))
        if step:
            picks = [_picks(actions[i], int(self._len[i])) for i in step]
            rewards[step] = self._put(step, self._core.step(step, picks))
        terminated = np.zeros(self.num_envs, dtype=bool)
        terminated[step] = self._ended[step]
        truncated = np.zeros(self.num_envs, dtype=bool)
        return self._obs(), rewards, terminated, truncated, self._infos()

    def action_masks(self) -> np.ndarray:
        """Per run, the allowed values of each row (see :meth:`DispatchEnv.action_masks`)."""
        m = np.ones((self.num_envs, self.max_pairs, 2), dtype=bool)
        m[:, :, 1] = self._mask == 1
        return m.reshape(self.num_envs, -1)

    def render(self):
        """Each run's frame at the current slot (``render_mode="rgb_array"``)."""
        return tuple(self._frames)

    def metrics(self, env: int) -> Optional[Dict[str, Any]]:
        """Run ``env``'s headline metrics once its window has ended (None while it runs)."""
        return self._core.metrics(env)
