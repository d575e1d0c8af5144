"""Environments for learning and for other tools: a dm_control task and a Gymnasium env.

Both fly the closed loop of :func:`standoff_mj.sim.rollout.build_rollout` (our blocks,
one replaced by the action's block) stepped a control step at a time with
``Rollout.advance``; no second copy of the loop.

* dm_env: ``standoff_mj.envs.load("track_moving", random=seed)`` returns a
  ``dm_control.rl.control.Environment`` (task: :class:`~standoff_mj.envs.task.StandoffTask`).
* Gymnasium: importing this package registers the ids of :data:`GYM_IDS`
  (``gymnasium.make("standoff_mj/StandoffTracking-v0")``).

Tasks (:data:`TASKS`): ``track_static``, ``track_moving``, ``track_3d`` (the paper's three
experiments), ``track_random`` (those three, a random start within 200 m and a random
heading); a preset name or a TOML path works too. Modules: ``actions`` (modes, bounds,
blocks), ``observations``, ``reward``, ``episodes`` (the episode distribution), ``task``
(dm_control), ``gym_env`` (Gymnasium), ``policies`` (the guidance law as a policy),
``views`` (rendering).
"""

from __future__ import annotations

from standoff_mj.envs.actions import ACTION_MODES, ActionError, VelocityLimits
from standoff_mj.envs.episodes import EpisodeDistribution
from standoff_mj.envs.reward import RewardWeights

__all__ = [
    "ACTION_MODES",
    "TASKS",
    "GYM_IDS",
    "ActionError",
    "EpisodeDistribution",
    "RewardWeights",
    "VelocityLimits",
    "episodes_for",
    "load",
    "register",
]

PAPER = ("paper-2d-static", "paper-2d-moving", "paper-3d")
# task name -> EpisodeDistribution keyword arguments
TASKS: dict[str, dict] = {
    "track_static": {"scenarios": ("paper-2d-static",)},
    "track_moving": {"scenarios": ("paper-2d-moving",)},
    "track_3d": {"scenarios": ("paper-3d",)},
    "track_random": {"scenarios": PAPER, "start_offset_m": 200.0, "random_yaw": True},
}
# Gymnasium id -> keyword arguments of StandoffTrackingEnv
GYM_IDS: dict[str, dict] = {
    "standoff_mj/StandoffTracking-v0": {**TASKS["track_moving"], "action_mode": "velocity"},
    "standoff_mj/StandoffTrackingAttitude-v0": {**TASKS["track_moving"], "action_mode": "attitude"},
    "standoff_mj/StandoffTrackingStatic-v0": {**TASKS["track_static"], "action_mode": "velocity"},
    "standoff_mj/StandoffTracking3D-v0": {**TASKS["track_3d"], "action_mode": "velocity"},
    "standoff_mj/StandoffTrackingRandom-v0": {**TASKS["track_random"], "action_mode": "velocity"},
}


def episodes_for(task_name: str, **overrides) -> EpisodeDistribution:
    """The episode distribution of a task name (:data:`TASKS`), a preset or a TOML path;
    ``overrides``: EpisodeDistribution fields to change."""
    if task_name in TASKS:
        kw = {**TASKS[task_name], **overrides}
    else:
        from standoff_mj.config.scenario import ScenarioError

        try:
            kw = {"scenarios": (task_name,), **overrides}
            return EpisodeDistribution(**kw)
        except ScenarioError as exc:
            raise ValueError(
                f"unknown task {task_name!r}: not one of {', '.join(TASKS)} and {exc}"
            ) from None
    return EpisodeDistribution(**kw)


def load(
    task_name: str,
    random=None,
    *,
    action_mode: str = "velocity",
    control_dt: float = 0.04,
    reward: RewardWeights | None = None,
    velocity_limits: VelocityLimits | None = None,
    track_loss_limit_s: float = 10.0,
    velocity_feedforward: bool = False,
    vehicle: int = 0,
    episodes: EpisodeDistribution | None = None,
    **episode_overrides,
):
    """A ``dm_control.rl.control.Environment`` for ``task_name`` (:data:`TASKS`, a preset or
    a TOML path). random: None, an int seed or a ``numpy.random.Generator`` (the episode
    draws). One ``step`` = one control step of ``control_dt`` [s] (``n_sub_steps`` physics
    steps, stepped by our scheduler). The time limit is each scenario's duration (dm_env:
    a LAST step with discount 1.0); crash, divergence or track loss end with discount 0.0.
    ``episodes`` or ``episode_overrides`` (EpisodeDistribution fields) change the draw.
    ``vehicle``: the one the policy flies in a fleet scenario (``TaskConfig.vehicle``)."""
    from dm_control.rl import control

    from standoff_mj.envs.task import StandoffPhysics, StandoffTask, TaskConfig, control_steps

    if episodes is None:
        episodes = episodes_for(task_name, **episode_overrides)
    elif episode_overrides:
        raise ValueError(f"pass episodes= or its fields, not both: {sorted(episode_overrides)}")
    config = TaskConfig(
        action_mode=action_mode,
        control_dt=control_dt,
        episodes=episodes,
        reward=reward if reward is not None else RewardWeights(),
        velocity_limits=velocity_limits if velocity_limits is not None else VelocityLimits(),
        track_loss_limit_s=track_loss_limit_s,
        velocity_feedforward=velocity_feedforward,
        vehicle=vehicle,
    )
    physics = StandoffPhysics()
    task = StandoffTask(config, random=random)
    n = control_steps(control_dt, physics.timestep())
    # time_limit stays infinite: episodes of one distribution may differ in duration, so
    # the task itself ends each at its scenario's (get_termination -> 1.0).
    return control.Environment(physics, task, n_sub_steps=n)


def register() -> list[str]:
    """Register :data:`GYM_IDS` with Gymnasium (done on import if gymnasium is installed);
    returns the ids."""
    import gymnasium as gym

    for env_id, kwargs in GYM_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id, entry_point="standoff_mj.envs.gym_env:StandoffTrackingEnv",
                kwargs=dict(kwargs),
            )  # fmt: skip
    return list(GYM_IDS)


try:  # gymnasium is the optional `envs` extra; dm_control (load) is a core dependency
    import gymnasium as _gym  # noqa: F401
except ImportError:  # pragma: no cover
    pass
else:
    register()
