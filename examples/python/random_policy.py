"""A random robot policy on the tiny city through the PettingZoo face of RobotFleetEnv.

    pip install ./crates/urbanhuro-py
    python examples/python/random_policy.py      # from the repository root
"""

import urbanhuro

env = urbanhuro.RobotFleetEnv("experiments/tiny.toml", rvs=20, seed=1, set={"sim.duration_min": 60})
obs, infos = env.reset(seed=1)
total = 0.0
while env.agents:
    actions = {a: env.action_space(a).sample(mask=obs[a]["action_mask"]) for a in env.agents}
    obs, rewards, terms, truncs, infos = env.step(actions)
    total += sum(rewards.values())
print(f"Eq. 2 reward of the fleet: {total:.1f}; metrics: {env.metrics()}")
