"""The Gymnasium environment with a random policy and with the paper's guidance law.

    python examples/envs_random_and_guidance.py

A random policy (uniform in the normalised action box, so in the SI one) for 10 s, then
the guidance law written as a policy on the observations (own state, target estimate;
never the truth) over the whole paper-2d-moving scenario, with its metrics beside those of
the plain rollout. The same task as dm_env: ``standoff_mj.envs.load("track_moving",
random=0)``.
"""

import gymnasium as gym
import numpy as np

import standoff_mj.envs  # noqa: F401  (registers standoff_mj/StandoffTracking-v0 and variants)
from standoff_mj import build_rollout, load_scenario
from standoff_mj.envs.policies import GuidancePolicy

# Random policy: 10 s of uniformly drawn velocity and yaw-rate commands.
env = gym.make("standoff_mj/StandoffTracking-v0", time_limit_s=10.0)
obs, info = env.reset(seed=0)
env.action_space.seed(0)
ret, done = 0.0, False
while not done:
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    ret += reward
    done = terminated or truncated
print(f"random:   return {ret:8.2f} over {info['t']:.1f} s, ended by {info['end_reason']!r}, "
      f"standoff error {info['standoff_error_m']:.0f} m")  # fmt: skip
env.close()

# The guidance law on the observations, with its acceleration feed-forward in the action,
# at the velocity-loop rate (20 ms): the whole 400 s scenario.
env = gym.make("standoff_mj/StandoffTracking-v0", control_dt=0.02, velocity_feedforward=True,
               scenario_seed=0)  # fmt: skip
obs, info = env.reset(seed=0)
policy = GuidancePolicy.for_env(env)
ret, done = 0.0, False
while not done:
    obs, reward, terminated, truncated, info = env.step(policy(obs))
    ret += reward
    done = terminated or truncated
m = env.unwrapped.result.metrics
ref = build_rollout(load_scenario("paper-2d-moving")).run().metrics
print(f"guidance: return {ret:8.2f} over {info['t']:.0f} s, status {info['status']}")
for k in ("settling_time", "standoff_rms", "standoff_max"):
    print(f"  {k:14s} env {getattr(m, k):8.3f}   rollout {getattr(ref, k):8.3f}")
print("own position at the end [m]:", np.round(obs["own_position_w"], 1))
env.close()
