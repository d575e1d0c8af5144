"""The Gymnasium environment: :class:`StandoffTrackingEnv` over the dm_control task.

It drives the same :class:`~standoff_mj.envs.task.StandoffTask` and
:class:`~standoff_mj.envs.task.StandoffPhysics` as ``standoff_mj.envs.load`` (so both
interfaces fly the same loop and return the same observations and rewards), with
Gymnasium 1.x's API: ``reset(seed=, options=)`` -> ``(obs, info)``; ``step(action)`` ->
``(obs, reward, terminated, truncated, info)`` (terminated: crash, divergence, track
loss beyond the limit; truncated: the time limit); ``render()`` with
``render_mode="rgb_array"``: the composite of our chase, onboard and overview views;
``close()``. Spaces: actions ``Box(-1, 1, (4,) or (7,), float32)``, normalised as
Stable-Baselines3 and Gymnasium's ``check_env`` recommend and mapped linearly onto the SI
bounds of :mod:`standoff_mj.envs.actions` (outside [-1, 1]: clipped, as Gymnasium's
``ClipAction``); with ``normalize_actions=False`` the SI box itself, float64, where an action
outside it is an :class:`~standoff_mj.envs.actions.ActionError` (as in dm_env).
Observations: a ``Dict`` of float64 boxes (:mod:`standoff_mj.envs.observations`), the
arrays dm_env returns (both checkers accept float64 whose arrays match it; positions,
velocities and covariances are unbounded, so those boxes are infinite). The episode
generator is Gymnasium's ``np_random`` (seeded by ``reset(seed=...)``).
``options={"scenario": Scenario}`` flies that scenario instead of a draw.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from standoff_mj.envs.actions import ActionBounds, VelocityLimits, normalized_to_physical
from standoff_mj.envs.episodes import EpisodeDistribution
from standoff_mj.envs.reward import RewardWeights
from standoff_mj.envs.task import StandoffPhysics, StandoffTask, TaskConfig

__all__ = ["StandoffTrackingEnv"]


class StandoffTrackingEnv(gym.Env):
    """Standoff tracking with camera + EKF as a Gymnasium environment.

    scenarios, variants, overrides, scenario_seed, start_offset_m, random_yaw,
    target_speed, time_limit_s: the :class:`EpisodeDistribution` (or pass ``episodes``);
    action_mode: ``velocity`` or ``attitude``; control_dt [s]; reward: a
    :class:`RewardWeights` or a dict of its fields; velocity_limits: a
    :class:`VelocityLimits` or a dict; track_loss_limit_s [s]; velocity_feedforward and
    vehicle (the one the policy flies in a fleet scenario; see
    :class:`~standoff_mj.envs.task.TaskConfig`); normalize_actions: True (default) for
    the [-1, 1] float32 action space, False for the SI one (module docstring);
    render_mode: None or ``"rgb_array"``; render_width, render_height [px].
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        scenarios=("paper-2d-moving",),
        *,
        action_mode: str = "velocity",
        control_dt: float = 0.04,
        episodes: EpisodeDistribution | None = None,
        reward: RewardWeights | dict | None = None,
        velocity_limits: VelocityLimits | dict | None = None,
        track_loss_limit_s: float = 10.0,
        velocity_feedforward: bool = False,
        vehicle: int = 0,
        normalize_actions: bool = True,
        render_mode: str | None = None,
        render_width: int = 960,
        render_height: int = 360,
        **episode_kwargs,
    ) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if episodes is None:
            episodes = EpisodeDistribution(scenarios, **episode_kwargs)
        elif episode_kwargs:
            raise ValueError(f"pass episodes= or its fields, not both: {sorted(episode_kwargs)}")
        if isinstance(reward, dict):
            reward = RewardWeights(**reward)
        if isinstance(velocity_limits, dict):
            velocity_limits = VelocityLimits(**velocity_limits)
        self.config = TaskConfig(
            action_mode=action_mode,
            control_dt=control_dt,
            episodes=episodes,
            reward=reward if reward is not None else RewardWeights(),
            velocity_limits=velocity_limits if velocity_limits is not None else VelocityLimits(),
            track_loss_limit_s=track_loss_limit_s,
            velocity_feedforward=velocity_feedforward,
            vehicle=vehicle,
        )
        self.physics = StandoffPhysics()
        self.task = StandoffTask(self.config, random=None)  # episodes draw from np_random
        b = self.task.bounds(self.physics)
        self.normalize_actions = bool(normalize_actions)
        if self.normalize_actions:
            self.action_space = gym.spaces.Box(-1.0, 1.0, (len(b.names),), np.float32)
        else:
            self.action_space = gym.spaces.Box(b.low, b.high, (len(b.names),), np.float64)
        from standoff_mj.envs.observations import gym_space

        self.observation_space = gym_space()
        self.render_mode = render_mode
        self.render_size = (int(render_width), int(render_height))
        self.metadata = {**self.metadata, "render_fps": round(1.0 / control_dt)}
        self._ended = True

    @property
    def action_bounds(self) -> ActionBounds:
        """The physical action's bounds [SI units], whichever space the env offers."""
        return self.task.bounds(self.physics)

    @property
    def scenario(self):
        """The current episode's scenario (None before the first reset)."""
        return self.task.scenario

    @property
    def result(self):
        """The finished episode's :class:`~standoff_mj.sim.result.Result` (None while running)."""
        return self.task.result

    @property
    def rollout(self):
        """The current episode's rollout."""
        return self.physics.rollout

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode: ``(observation, info)``. ``seed`` reseeds ``np_random``;
        ``options``: ``{"scenario": Scenario}`` to fly that scenario instead of a draw."""
        super().reset(seed=seed)
        options = dict(options or {})
        scenario = options.pop("scenario", None)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)} (allowed: scenario)")
        task, physics = self.task, self.physics
        physics.reset()
        if scenario is None:
            scenario = self.config.episodes.sample(self.np_random)
        task.begin_episode(physics, scenario)
        self._ended = False
        return task.get_observation(physics), task.info(physics)

    def step(self, action):
        """One control step: ``(observation, reward, terminated, truncated, info)``;
        ``action`` in :attr:`action_space` (normalised: clipped into it)."""
        if self._ended:
            raise RuntimeError("step() after the episode ended (or before reset()): call reset()")
        task, physics = self.task, self.physics
        if self.normalize_actions:
            action = normalized_to_physical(action, task.bounds(physics))
        task.before_step(action, physics)
        physics.step(task.n_sub_steps)
        task.after_step(physics)
        self._ended = task.get_termination(physics) is not None
        return (
            task.get_observation(physics),
            float(task.get_reward(physics)),
            task.terminated,
            task.truncated,
            task.info(physics),
        )

    def render(self):
        """``render_mode="rgb_array"``: (height, width, 3) uint8 composite of the chase,
        onboard and overview views at the latest log sample; None without a render mode."""
        if self.render_mode is None:
            return None
        if self.physics.rollout is None:
            raise RuntimeError("render() before reset()")
        from standoff_mj.envs.views import render_composite

        w, h = self.render_size
        return render_composite(self.physics.rollout, w, h)

    def close(self) -> None:
        """Release the episode (safe to call twice)."""
        self.physics.reset()
        self._ended = True
