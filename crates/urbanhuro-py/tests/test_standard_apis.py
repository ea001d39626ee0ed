"""The standard checks RL libraries rely on: Gymnasium's ``check_env`` (with rendering and its
determinism checks) and ``gymnasium.make`` by name, PettingZoo's ``api_test`` through
``parallel_to_aec``, ``parallel_api_test`` and ``parallel_seed_test``, frames from ``render()``,
``RecordVideo``, the vector forms (each run exactly its single environment), and the shipped
files inside the package."""

import os
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from pettingzoo.utils.conversions import parallel_to_aec

import urbanhuro
from urbanhuro import _core

ROBOT = _core.ROBOT_COLOURS

TINY = "tiny"
SHORT = {"sim.duration_min": 20}


def fleet(**kw):
    return urbanhuro.RobotFleetEnv(TINY, rvs=20, seed=1, set=SHORT, **kw)


def dispatch(**kw):
    return urbanhuro.DispatchEnv(TINY, rvs=20, seed=1, max_pairs=64, set=SHORT, **kw)


def test_gymnasium_make_by_name_and_check_env_with_rendering():
    env = gymnasium.make("urbanhuro/Dispatch-v0", experiment=TINY, rvs=20, max_pairs=64,
                         set=SHORT, render_mode="rgb_array")
    assert isinstance(env.unwrapped, urbanhuro.DispatchEnv)
    check_env(env.unwrapped)


def test_pettingzoo_aec_api_and_seed_tests():
    api_test(parallel_to_aec(fleet(max_cycles=30)), num_cycles=30)
    parallel_seed_test(lambda: fleet(max_cycles=30), num_cycles=30)


def test_observations_lie_in_their_spaces_for_a_whole_run():
    env = fleet()
    obs, _ = env.reset(seed=2)
    space = env.observation_space("robot_0")
    assert np.isfinite(space["observation"].low).all()
    steps = 0
    while env.agents:
        for o in obs.values():
            assert space.contains(o), o
        acts = {a: int(np.flatnonzero(o["action_mask"])[-1]) for a, o in obs.items()}
        obs, _, _, _, _ = env.step(acts)
        steps += 1
    assert steps > 10


def robot_pixels(frame):
    return sum(int((frame == np.frombuffer(bytes(c), dtype=np.uint8)).all(axis=2).sum()) for c in ROBOT)


def test_render_gives_frames_of_the_city_on_both_environments():
    env = fleet(render_mode="rgb_array", render_size=64)
    env.reset(seed=1)
    f = env.render()
    assert f.dtype == np.uint8 and f.ndim == 3 and f.shape[2] == 3
    assert max(f.shape[:2]) <= 64 and f.shape[0] % 2 == 0 and f.shape[1] % 2 == 0
    assert robot_pixels(f) > 0
    env.step({a: urbanhuro.STAY for a in env.agents})
    assert env.render() is not f
    assert fleet().render() is None
    d = dispatch(render_mode="rgb_array")
    d.reset(seed=1)
    assert d.render().shape[2] == 3
    with pytest.raises(ValueError, match="render_mode"):
        dispatch(render_mode="human")


def test_record_video_writes_a_movie(tmp_path):
    if os.environ.get("URBANHURO_REQUIRE_TOOLS"):
        import moviepy  # noqa: F401  (CI installs it: fail, never skip)
    else:
        pytest.importorskip("moviepy")
    env = gymnasium.make("urbanhuro/Dispatch-v0", experiment=TINY, rvs=20, max_pairs=64,
                         set=SHORT, render_mode="rgb_array")
    env = gymnasium.wrappers.RecordVideo(env, str(tmp_path), episode_trigger=lambda e: True,
                                         disable_logger=True)
    obs, _ = env.reset(seed=1)
    done = False
    while not done:
        obs, _, term, trunc, _ = env.step(obs["mask"].copy())
        done = term or trunc
    env.close()
    movies = list(tmp_path.glob("*.mp4"))
    assert movies and movies[0].stat().st_size > 1000


def single_dispatch_run(seed):
    env = dispatch()
    obs, _ = env.reset(seed=seed)
    out = [obs["pairs"].copy()]
    done = False
    while not done:
        obs, r, done, _, _ = env.step(obs["mask"].copy())
        out.append(obs["pairs"].copy())
    return out


def test_dispatch_vector_env_is_its_runs_side_by_side():
    vec = gymnasium.make_vec("urbanhuro/Dispatch-v0", num_envs=2,
                             vectorization_mode="vector_entry_point",
                             experiment=TINY, rvs=20, max_pairs=64, set=SHORT)
    assert isinstance(vec, gymnasium.vector.VectorEnv)
    obs, info = vec.reset(seed=5)
    assert vec.observation_space.contains(obs)
    runs = [single_dispatch_run(5), single_dispatch_run(6)]
    got = [[obs["pairs"][0].copy()], [obs["pairs"][1].copy()]]
    ended = [False, False]
    restarted = [None, None]
    while restarted[0] is None or restarted[1] is None:
        obs, rew, term, trunc, info = vec.step(obs["mask"].copy())
        assert rew.shape == (2,) and info["minute"].shape == (2,)
        for i in range(2):
            if not ended[i]:
                got[i].append(obs["pairs"][i].copy())
                ended[i] = bool(term[i])
            elif restarted[i] is None:
                # Next-step autoreset: the run starts its next seed (5 + i + 2), reward 0.
                assert rew[i] == 0 and not term[i]
                restarted[i] = obs["pairs"][i].copy()
    for i in range(2):
        assert len(got[i]) == len(runs[i])
        assert all(np.array_equal(a, b) for a, b in zip(got[i], runs[i]))
        again, _ = dispatch().reset(seed=7 + i)
        assert np.array_equal(restarted[i], again["pairs"])
    vec.close()


def test_fleet_vector_env_is_its_runs_side_by_side():
    def alone(seed, steps):
        env = fleet()
        obs, mask, _ = env.reset_arrays(seed=seed)
        out = [obs.copy()]
        for _ in range(steps):
            obs, mask, _, done = env.step_arrays(np.full(20, urbanhuro.STAY))
            out.append(obs.copy())
        return out

    vec = urbanhuro.RobotFleetVecEnv(2, TINY, rvs=20, seed=3, set=SHORT)
    obs, mask, active = vec.reset_arrays()
    assert obs.shape == (2, 20, urbanhuro.N_FEATURES) and mask.shape == (2, 20, 9)
    got = [[obs[0].copy()], [obs[1].copy()]]
    for _ in range(25):
        obs, mask, reward, done = vec.step_arrays(np.full((2, 20), urbanhuro.STAY))
        assert not done.any()
        for i in range(2):
            got[i].append(obs[i].copy())
    for i, seed in enumerate((3, 4)):
        assert all(np.array_equal(a, b) for a, b in zip(got[i], alone(seed, 25)))


def test_the_package_carries_its_experiments_and_networks(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no checkout here
    data = urbanhuro.DATA.resolve()
    assert Path(urbanhuro.experiment_path("quick")).resolve().is_relative_to(data)
    for name in ["dsrqn-default", "dsrqn-no-regional", "dsrqn-no-neighbor", "dsrqn-no-penalty"]:
        p = Path(_core.resolve_checkpoint(f"models/{name}.ckpt")).resolve()
        assert p.is_relative_to(data) and p.stat().st_size > 1000, p
    assert os.environ["URBANHURO_DATA"] == str(urbanhuro.DATA)
    # Every experiment and network of the repository is in the package.
    repo = Path(__file__).resolve().parents[3]
    for kind, pattern in [("experiments", "*.toml"), ("models", "*.ckpt")]:
        for f in (repo / kind).glob(pattern):
            assert (data / kind / f.name).is_file(), f"{kind}/{f.name} is not in the package"
    with pytest.raises(ValueError, match="shipped: .*quick"):
        urbanhuro.experiment_path("no-such-experiment")
