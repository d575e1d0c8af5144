"""standoff_mj.envs: the dm_control task and the Gymnasium environment over our loop (issue 16)."""

import math
import re
import unittest
import warnings

import numpy as np
import pytest
from dm_env import test_utils

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import standoff_mj.envs as envs  # noqa: E402  (after the importorskip)
from standoff_mj.config import scenario as sc  # noqa: E402
from standoff_mj.envs.actions import (  # noqa: E402
    ActionError,
    action_bounds,
    normalized_to_physical,
    physical_to_normalized,
)
from standoff_mj.envs.episodes import EpisodeDistribution  # noqa: E402
from standoff_mj.envs.gym_env import StandoffTrackingEnv  # noqa: E402
from standoff_mj.envs.observations import OBSERVATION_SHAPES  # noqa: E402
from standoff_mj.envs.policies import GuidancePolicy  # noqa: E402
from standoff_mj.envs.reward import RewardWeights, reward, reward_terms  # noqa: E402
from standoff_mj.signals import (  # noqa: E402
    Frame,
    TargetEstimate,
    TargetState,
    TrackStatus,
    VehicleState,
)
from standoff_mj.sim.rollout import build_rollout  # noqa: E402
from standoff_mj.world.physics import Simulation  # noqa: E402

# check_env's advice we do not follow on purpose: positions, velocities, covariances are
# unbounded (as in Gymnasium's own MuJoCo envs). Any other warning fails the test.
ADVISORY = ("infinity. This is probably too",)


def _check(env, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, **kw)
    other = [str(w.message) for w in caught if not any(a in str(w.message) for a in ADVISORY)]
    assert not other, other


# ----------------------------------------------------------------------------- Gymnasium API
@pytest.mark.parametrize("env_id", list(envs.GYM_IDS))
@pytest.mark.parametrize("mode", ["velocity", "attitude", "velocity+ff"])
def test_check_env_every_registered_id_and_action_mode(env_id, mode):
    kw = {"action_mode": "velocity", "velocity_feedforward": True} if mode == "velocity+ff" else {
        "action_mode": mode}  # fmt: skip
    env = gym.make(env_id, **kw)
    # The render check (a GL context and a composite per render mode) once is enough.
    render = env_id == "standoff_mj/StandoffTracking-v0" and mode == "velocity"
    _check(env.unwrapped, skip_render_check=not render)
    env.close()


def test_render_rgb_array_from_our_views_after_reset_and_steps():
    env = gym.make("standoff_mj/StandoffTracking-v0", render_mode="rgb_array",
                   render_width=320, render_height=120)  # fmt: skip
    env.reset(seed=0)
    img0 = env.render()
    for _ in range(5):
        env.step(np.zeros(4))
    img = env.render()
    for im in (img0, img):
        assert im.shape == (120, 320, 3) and im.dtype == np.uint8
        assert im.std() > 1.0  # a picture, not a blank buffer
    env.close()
    env.close()  # twice is allowed


# Stable-Baselines3's check_env (not a dependency): the checks that apply to a Dict of
# Boxes with a Box action space, written out.
@pytest.mark.parametrize("mode", ["velocity", "attitude", "velocity+ff"])
def test_default_spaces_pass_the_sb3_checks_and_check_env_without_a_warning(mode):
    kw = {"action_mode": "velocity", "velocity_feedforward": True} if mode == "velocity+ff" else {
        "action_mode": mode}  # fmt: skip
    env = StandoffTrackingEnv(**kw)
    space = env.action_space
    n = 7 if mode == "velocity+ff" else 4
    assert isinstance(space, gym.spaces.Box) and space.shape == (n,)
    assert space.dtype == np.float32  # SB3 warns otherwise ("to avoid cast errors")
    # SB3: symmetric and normalised, exactly -1 and 1 (finite bounds asserted too).
    assert np.all(space.low == -1.0) and np.all(space.high == 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # The one advisory left, by exact message: unbounded observations (module comment).
        warnings.filterwarnings(
            "ignore", r".*A Box observation space (minimum|maximum) value is -?infinity"
        )
        check_env(env, skip_render_check=True)
        obs, _ = env.reset(seed=1)
        steps = [env.step(space.sample()) for _ in range(3)]
    for o in [obs] + [st[0] for st in steps]:
        assert o.keys() == env.observation_space.spaces.keys()
        for k, box in env.observation_space.spaces.items():
            # SB3's _check_obs: ndarray of the space's shape, castable dtype, in bounds.
            assert isinstance(o[k], np.ndarray) and o[k].shape == box.shape, k
            assert o[k].dtype == box.dtype and np.can_cast(o[k].dtype, box.dtype), k
            assert np.all(o[k] >= box.low) and np.all(o[k] <= box.high), k
        assert o in env.observation_space
    # SB3's _check_box_obs would warn on one key: the (6, 6) covariance is not 1-D (its
    # policies flatten each Box key, so it works; the layout is dm_env's too).
    odd = [k for k, b in env.observation_space.spaces.items() if len(b.shape) != 1]
    assert odd == ["target_covariance"]
    env.close()


@pytest.mark.parametrize("mode", ["velocity", "attitude"])
def test_normalized_actions_map_linearly_onto_the_si_box_and_are_clipped(mode):
    norm = StandoffTrackingEnv(action_mode=mode)
    phys = StandoffTrackingEnv(action_mode=mode, normalize_actions=False)
    b = norm.action_bounds
    assert phys.action_space.dtype == np.float64  # the SI box, as before
    assert np.array_equal(phys.action_space.low, b.low)
    assert np.array_equal(phys.action_space.high, b.high)
    # The map: -1 -> low, +1 -> high, 0 -> the middle, exactly (halves of binary floats).
    assert np.array_equal(normalized_to_physical(-np.ones(4), b), b.low)
    assert np.array_equal(normalized_to_physical(np.ones(4), b), b.high)
    assert np.array_equal(normalized_to_physical(np.zeros(4), b), 0.5 * (b.low + b.high))
    u = np.array([0.5, -0.25, 0.75, -1.0], dtype=np.float32)
    a = normalized_to_physical(u, b)
    np.testing.assert_allclose(physical_to_normalized(a, b), u, rtol=0, atol=1e-15)  # rounding
    # Outside [-1, 1]: clipped as gymnasium.wrappers.ClipAction, not an error.
    wild = np.array([5.0, -3.0, 1.5, -1e6])
    assert np.array_equal(normalized_to_physical(wild, b), normalized_to_physical(
        np.clip(wild, -1.0, 1.0), b))  # fmt: skip
    # End to end: the normalised env flies what the SI env flies, bit for bit.
    o_n, _ = norm.reset(seed=3)
    o_p, _ = phys.reset(seed=3)
    if mode == "velocity":  # the guidance policy answers in either space
        g_n, g_p = GuidancePolicy.for_env(norm)(o_n), GuidancePolicy.for_env(phys)(o_p)
        assert np.all(np.abs(g_n) <= 1.0)
        # The map there and back: a few ulp of commands up to 30 m/s.
        np.testing.assert_allclose(normalized_to_physical(g_n, b), g_p, rtol=1e-15, atol=1e-12)
    for un in (u, wild, np.zeros(4, np.float32)):
        o_n, r_n, *_ = norm.step(un)
        o_p, r_p, *_ = phys.step(normalized_to_physical(un, b))
        assert r_n == r_p
        for k in OBSERVATION_SHAPES:
            assert np.array_equal(o_n[k], o_p[k]), k
    # The SI space still rejects what leaves it; the normalised one a shape or a NaN only.
    with pytest.raises(ActionError, match="outside"):
        phys.step(b.high * 1.5 + 0.1)
    with pytest.raises(ActionError, match=r"shape \(4,\)"):
        norm.step(np.zeros(3))
    with pytest.raises(ActionError, match="not finite"):
        norm.step(np.array([0.0, np.inf, 0.0, 0.0]))
    norm.close()
    phys.close()


def test_step_before_reset_and_after_the_end_is_an_error():
    env = StandoffTrackingEnv(time_limit_s=0.08)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(4))
    env.reset(seed=0)
    env.step(np.zeros(4))
    _, _, term, trunc, info = env.step(np.zeros(4))
    assert trunc and not term and info["end_reason"] == "time limit"
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(4))


# ----------------------------------------------------------------------------- dm_env
class TestDmEnvConformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """dm_env's own conformance suite: every observation matches observation_spec, rewards
    and discounts their specs, reset/step semantics; the sequence reaches an episode end."""

    def make_object_under_test(self):
        return envs.load("track_moving", random=3, time_limit_s=0.4)

    def make_action_sequence(self):
        for _ in range(25):  # 10 steps per 0.4 s episode: crosses two episode ends
            yield self.make_action()


@pytest.mark.parametrize("task", list(envs.TASKS))
@pytest.mark.parametrize("mode", ["velocity", "attitude"])
def test_dm_observations_match_the_spec_and_the_control_step(task, mode):
    env = envs.load(task, random=1, action_mode=mode, time_limit_s=2.0)
    spec = env.observation_spec()
    assert set(spec) == set(OBSERVATION_SHAPES)
    assert env.control_timestep() == pytest.approx(0.04)  # 40 steps of the 1 ms MJCF step
    ts = env.reset()
    a = env.action_spec()
    hover = np.zeros(4) if mode == "velocity" else np.array([a.maximum[0] / 2, 0, 0, 0])
    t0 = env.physics.time()
    for _ in range(5):
        for k, s in spec.items():
            s.validate(ts.observation[k])
        ts = env.step(hover)
    # One env step = one Rollout.advance of n_sub_steps: 5 steps are 0.2 s of physics.
    assert env.physics.time() - t0 == pytest.approx(0.2, abs=1e-9)
    assert env.physics.rollout.steps == 200


@pytest.mark.parametrize(
    "action, match",
    [
        (np.array([31.0, 0.0, 0.0, 0.0]), r"vx = .*31\.0.* outside \[-30, 30\] m/s"),
        (np.array([0.0, 0.0, -20.5, 0.0]), r"vz = .*-20\.5.* outside \[-20, 20\] m/s"),
        (np.array([0.0, 0.0, 0.0, 1.6]), r"yaw_rate = .*1\.6.* outside \[-1\.5, 1\.5\] rad/s"),
        (np.array([0.0, np.nan, 0.0, 0.0]), r"vy = .*nan"),
        (np.zeros(3), r"shape \(4,\) \[vx, vy, vz, yaw_rate\], got shape \(3,\)"),
    ],
)
def test_dm_actions_outside_the_spec_are_rejected_naming_the_component(action, match):
    env = envs.load("track_moving", random=0)
    env.reset()
    with pytest.raises(ActionError, match=match):
        env.step(action)


def test_action_bounds_come_from_the_mjcf_and_the_attitude_loop():
    sim = Simulation()
    s = sc.load("paper-2d-moving")
    b = action_bounds("attitude", s, sim.rotor_thrust_max)
    assert b.high[0] == 4.0 * sim.rotor_thrust_max  # total thrust of four rotors at ctrlrange max
    assert b.high[0] > sim.mass * sim.gravity  # hover is inside the box
    assert tuple(b.high[1:]) == (s.control.attitude.rate_max_rp,) * 2 + (
        s.control.attitude.rate_max_yaw,)  # fmt: skip
    env = envs.load("track_moving", action_mode="attitude")
    env.reset()
    with pytest.raises(ActionError, match=r"thrust = .*-1\.0.* N is outside \[0, "):
        env.step(np.array([-1.0, 0.0, 0.0, 0.0]))


def test_bad_task_and_control_step_are_named():
    with pytest.raises(ValueError, match="unknown task 'track_nowhere'"):
        envs.load("track_nowhere")
    with pytest.raises(ValueError, match=r"control_dt = 0\.0405 s must be a whole multiple of the "
                                         r"physics step"):  # fmt: skip
        envs.load("track_moving", control_dt=0.0405)
    env = envs.load("track_moving", control_dt=0.01)  # 1 ms multiple, not of the 20 ms loop
    loop = r"velocity loop \(control\.velocity_hz\) period 0\.02 s"
    with pytest.raises(
        ValueError, match=r"control_dt = 0\.01 s must be a whole multiple of the " + loop
    ):
        env.reset()
    env = envs.load("track_moving", control_dt=0.004, action_mode="attitude", random=0)
    env.reset()  # the rate loop runs every 4 ms: fine
    with pytest.raises(ValueError, match="random must be None, an int seed or a numpy"):
        envs.load("track_moving", random=np.random.RandomState(0))


# ----------------------------------------------------------------------------- determinism
def _gym_episode(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [obs]
    rewards, flags = [], []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        rewards.append(r)
        flags.append((term, trunc))
        if term or trunc:
            break
    return out, rewards, flags, info


def _same(obs_a, obs_b):
    assert len(obs_a) == len(obs_b)
    for a, b in zip(obs_a, obs_b, strict=True):
        for k in OBSERVATION_SHAPES:
            assert np.array_equal(a[k], b[k]), k  # bit for bit, not approximately


def test_seeded_determinism_bit_for_bit_in_both_interfaces():
    env = StandoffTrackingEnv()
    space = env.action_space
    space.seed(5)
    actions = [space.sample() * 0.3 for _ in range(60)]  # random but flyable commands
    # dm_env takes the SI action the Gymnasium env maps its normalised one to.
    si_actions = [normalized_to_physical(a, env.action_bounds) for a in actions]
    kw = {"scenarios": envs.PAPER, "start_offset_m": 200.0, "random_yaw": True}
    a, b = StandoffTrackingEnv(**kw), StandoffTrackingEnv(**kw)
    ep_a = _gym_episode(a, 11, actions)
    _gym_episode(a, 99, actions[:5])  # another episode in between: nothing carries over
    ep_a2 = _gym_episode(a, 11, actions)
    ep_b = _gym_episode(b, 11, actions)
    for ep in (ep_a2, ep_b):
        _same(ep_a[0], ep[0])
        assert ep_a[1] == ep[1] and ep_a[2] == ep[2]
    assert ep_a[3]["scenario_seed"] == ep_b[3]["scenario_seed"]
    # dm_env: same random seed, same actions -> the same episode; and the same as Gymnasium's
    # (both draw the episode from numpy's default_rng(seed)).
    dms = [envs.load("track_random", random=11) for _ in range(2)]
    runs = []
    for d in dms:
        ts = d.reset()
        obs, rew = [ts.observation], []
        for act in si_actions:
            ts = d.step(act)
            obs.append(ts.observation)
            rew.append(ts.reward)
        runs.append((obs, rew))
    _same(runs[0][0], runs[1][0])
    assert runs[0][1] == runs[1][1]
    _same(runs[0][0], ep_a[0])
    assert runs[0][1] == ep_a[1]
    # A different seed is a different episode.
    other = _gym_episode(b, 12, actions[:3])
    assert other[3]["scenario_seed"] != ep_a[3]["scenario_seed"]


# ----------------------------------------------------------------------------- vector envs
@pytest.mark.parametrize("mode", ["sync", "async"])
def test_gymnasium_vector_envs(mode):
    venv = gym.make_vec("standoff_mj/StandoffTracking-v0", num_envs=2, vectorization_mode=mode)
    obs, info = venv.reset(seed=[1, 2])
    assert obs["own_position_w"].shape == (2, 3)
    assert obs["target_covariance"].shape == (2, 6, 6)
    for _ in range(3):
        obs, r, term, trunc, info = venv.step(np.zeros((2, 4)))
    assert r.shape == (2,) and term.shape == (2,) and np.all(np.isfinite(r))
    assert obs["time"][:, 0] == pytest.approx([0.12, 0.12])
    venv.close()


# ----------------------------------------------------------------------------- episodes
def test_episode_distribution_draws_within_its_ranges_reproducibly():
    d = EpisodeDistribution(envs.PAPER, start_offset_m=200.0, random_yaw=True)
    draws = [d.sample(np.random.default_rng(k)) for k in range(30)]
    again = [d.sample(np.random.default_rng(k)) for k in range(30)]
    assert draws == again
    bases = {b.name: b for b in d.scenarios}
    for s in draws:
        b = bases[s.name]
        off = np.hypot(s.uav.position[0] - b.uav.position[0], s.uav.position[1] - b.uav.position[1])
        assert off <= 200.0 and s.uav.position[2] == b.uav.position[2]
        assert -math.pi <= s.uav.yaw < math.pi
    assert len({s.name for s in draws}) == 3 and len({s.seed for s in draws}) == 30
    speeds = EpisodeDistribution(("paper-2d-moving",), target_speed=(4.0, 8.0), scenario_seed=0)
    s = speeds.sample(np.random.default_rng(0))
    assert 4.0 <= s.target.max_speed() <= 8.0 and s.seed == 0
    v = EpisodeDistribution(("paper-2d-static",),
                            variants=[['target.profile="circle"', "target.speed=5"]])  # fmt: skip
    assert v.sample(np.random.default_rng(0)).target.profile == "circle"


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"scenarios": ("no-such-preset",)}, "no-such-preset"),
        ({"start_offset_m": -1.0}, "start_offset_m must be >= 0 m, got -1.0"),
        ({"target_speed": (5.0, 1.0)}, r"target_speed must be \(low, high\)"),
        ({"scenarios": ("paper-2d-moving",), "target_speed": (1.0, 25.0)}, "target.speed"),
        ({"weights": (1.0, 2.0)}, "weights must be 1 numbers"),
        ({"scenario_seed": -3}, "scenario_seed must be None or an int >= 0, got -3"),
    ],
)
def test_bad_episode_distributions_are_named(kw, match):
    with pytest.raises(ValueError, match=match):
        EpisodeDistribution(**kw)


# ----------------------------------------------------------------------------- reward, ends
def _frame(uav, target, status=TrackStatus.TRACKING, rotors=None):
    est = TargetEstimate(0.0, target, (0.0,) * 3, np.eye(4), (1.0,) * 6, status, math.nan)
    return Frame(0.0, VehicleState(0.0, uav, (0.0,) * 3, (1.0, 0, 0, 0), (0.0,) * 3),
                 TargetState(0.0, target, (0.0,) * 3, (0.0,) * 3, 0.0), est, target, rotors,
                 None)  # fmt: skip


def test_reward_terms_against_hand_computed_values():
    s = sc.load("paper-2d-moving")  # R = 300 m, 2-D at 100 m
    hover = 2.0
    f = _frame((330.0, 40.0, 104.0), (0.0, 0.0, 0.0), TrackStatus.LOST, (2.0, 3.0, 2.0, 1.0))
    t = reward_terms(f, s.guidance, hover)
    assert t["standoff_error_m"] == pytest.approx(math.hypot(330.0, 40.0) - 300.0, abs=1e-12)
    assert t["height_error_m"] == pytest.approx(4.0, abs=1e-12)
    assert t["effort"] == pytest.approx((0 + 0.25 + 0 + 0.25) / 4, abs=1e-15)
    assert t["lost"] == 1.0
    w = RewardWeights(standoff=2.0, height=3.0, effort=4.0, track_loss=5.0, crash=7.0)
    expect = -0.04 * (2 * t["standoff_error_m"] / 300 + 3 * 4.0 / 300 + 4 * 0.125 + 5.0)
    assert reward(t, w, 300.0, 0.04, False) == pytest.approx(expect, rel=1e-12)
    assert reward(t, w, 300.0, 0.04, True) == pytest.approx(expect - 7.0, rel=1e-12)
    s3 = sc.load("paper-3d")  # H = 100 m above the target
    t3 = reward_terms(_frame((300.0, 0.0, 150.0), (0.0, 0.0, 40.0)), s3.guidance, hover)
    assert t3["height_error_m"] == pytest.approx(10.0) and t3["lost"] == 0.0


def test_crash_terminates_with_the_penalty():
    env = StandoffTrackingEnv(action_mode="attitude", normalize_actions=False)  # thrust [N]
    env.reset(seed=0)
    # No thrust: free fall from 100 m (about 4.5 s) into the health monitor's crash height.
    for _ in range(200):
        obs, r, term, trunc, info = env.step(np.zeros(4))
        if term or trunc:
            break
    assert term and not trunc and info["status"] == "crashed"
    assert "hit the ground" in info["end_reason"]
    assert r < -env.config.reward.crash + 1e-9
    # Fall with quadratic drag from 100 m to the 0.3 m crash height: terminal speed
    # v_t = sqrt(m g / k), t = v_t / g * arccosh(exp(h g / v_t^2)) (5.48 s; 4.51 s in vacuum).
    # Late by at most the motor lag (thrust decays with tau), one health check (log rate)
    # and one control step.
    sim = env.physics.sim
    vt = math.sqrt(sim.mass * sim.gravity / sim.drag_coefficient)
    t_ref = vt / sim.gravity * math.acosh(math.exp((100.0 - 0.3) * sim.gravity / vt**2))
    late = sim.motor_tau + 1.0 / env.scenario.output.log_hz + env.config.control_dt
    assert t_ref - 0.04 <= info["t"] <= t_ref + late


def test_track_loss_beyond_the_limit_terminates():
    # A camera that sees 500 m never finds a target 1131 m away: searching until the limit.
    env = StandoffTrackingEnv(overrides=("camera.max_range_m=500.0",), track_loss_limit_s=1.0)
    env.reset(seed=0)
    for _ in range(100):
        obs, r, term, trunc, info = env.step(np.zeros(4))
        if term or trunc:
            break
    assert term
    # Ends at the first control step past the limit (t = 1.00 s, up to rounding of 25 x 0.04).
    assert re.fullmatch(r"track searching for 1\.0\d s > track_loss_limit_s = 1 s at t = 1\.0\d s",
                        info["end_reason"]), info["end_reason"]  # fmt: skip
    assert obs["track_status"].tolist() == [1.0, 0.0, 0.0, 0.0, 0.0]
    assert obs["detection_fresh"][0] == 0.0


def test_attitude_mode_flies_through_the_rate_loop():
    env = StandoffTrackingEnv(action_mode="attitude", normalize_actions=False)  # SI units
    obs, _ = env.reset(seed=0)
    sim = env.physics.sim
    z0 = obs["own_position_w"][2]
    hover = sim.mass * sim.gravity
    for _ in range(50):  # 2 s at hover thrust, yawing at 0.5 rad/s
        obs, *_ = env.step(np.array([hover, 0.0, 0.0, 0.5]))
    from standoff_mj.frames import wrap_angle, yaw_from_quat

    dyaw = wrap_angle(yaw_from_quat(tuple(obs["own_quat_wb"])) - sc.load("paper-2d-moving").uav.yaw)
    # Analytic reference: the rate loop's PI on yaw rate (J cancels: kp, ki in rad/s^2 per
    # rad/s) gives r/r_ref = (kp s + ki) / (s^2 + kp s + ki); its step response and integral
    # at 2 s (the slow pole -0.26/s leaves a 2 % overshoot tail). Differences: the 30 ms
    # motor lag (delays the yaw by ~0.5 rad/s * 0.03 s = 0.015 rad) and the 250 Hz loop.
    g = env.scenario.control.rate
    r1, r2 = np.roots([1.0, g.kp_yaw, g.ki_yaw])
    a1, a2 = np.linalg.solve([[1.0, 1.0], [r1, r2]], [-1.0, g.kp_yaw])
    t = 2.0
    rate_ref = 0.5 * (1 + a1 * np.exp(r1 * t) + a2 * np.exp(r2 * t))
    yaw_ref = 0.5 * (t + a1 / r1 * (np.exp(r1 * t) - 1) + a2 / r2 * (np.exp(r2 * t) - 1))
    assert obs["own_rate_b"][2] == pytest.approx(rate_ref, abs=0.005)
    assert dyaw == pytest.approx(yaw_ref, abs=0.02)
    # Collective = m g along a level body: the height holds to centimetres over 2 s.
    assert abs(obs["own_position_w"][2] - z0) < 0.05


# ----------------------------------------------------------------------------- guidance policy
# Seed-to-seed standard deviation of our rollout's metrics (seeds 1-5, measured once): the
# noise the environment must stay within. (settling [s], standoff RMS [m], max [m], height RMS)
NOISE = {
    "paper-2d-static": (0.034, 0.0062, 0.013, None),
    "paper-2d-moving": (0.115, 0.0095, 0.061, None),
    "paper-3d": (5.5, 0.084, 0.25, 0.062),
}


def _fly_guidance(name, **kw):
    env = StandoffTrackingEnv((name,), scenario_seed=0, control_dt=0.02, **kw)
    obs, _ = env.reset(seed=0)
    policy = GuidancePolicy.for_env(env)
    policy.reset()
    while True:
        obs, r, term, trunc, info = env.step(policy(obs))
        if term or trunc:
            return env.result, info


@pytest.mark.slow
@pytest.mark.parametrize("name", list(NOISE))
def test_guidance_policy_through_the_velocity_env_matches_the_rollout(name):
    """The paper's law as a policy on the observations (estimate, never truth), with its
    acceleration feed-forward in the action, at the velocity-loop rate: the rollout's
    metrics within the seed-to-seed noise. (Measured: settling equal to the log sample,
    RMS within 1 mm: the one difference is that the policy sees the estimate before the
    camera frame of the same tick.)"""
    res, info = _fly_guidance(name, velocity_feedforward=True)
    ref = build_rollout(sc.load(name)).run()
    assert info["end_reason"] == "time limit" and res.status == ref.status == "ok"
    m, r = res.metrics, ref.metrics
    ds, drms, dmax, dh = NOISE[name]
    assert abs(m.settling_time - r.settling_time) <= ds
    assert abs(m.standoff_rms - r.standoff_rms) <= drms
    assert abs(m.standoff_max - r.standoff_max) <= dmax
    if dh is not None:
        assert abs(m.height_rms - r.height_rms) <= dh


@pytest.mark.slow
def test_guidance_policy_without_feedforward_matches_the_rollout_without_it():
    """The 4-component velocity action has no feed-forward: the same lag (1.85 m RMS at
    R = 200 m) as our rollout with guidance.feedforward_dt = 0, so the environment adds
    nothing but the missing feed-forward."""
    res, _ = _fly_guidance("paper-2d-static")
    no_ff = sc.apply_overrides(sc.load("paper-2d-static"), ["guidance.feedforward_dt=0.0"])
    ref = build_rollout(no_ff).run()
    ds, drms, dmax, _ = NOISE["paper-2d-static"]
    m, r = res.metrics, ref.metrics
    assert abs(m.settling_time - r.settling_time) <= ds
    assert abs(m.standoff_rms - r.standoff_rms) <= drms
    assert abs(m.standoff_max - r.standoff_max) <= dmax
    assert m.standoff_rms > 10 * drms  # and the lag is real, far above the noise


@pytest.mark.parametrize("task, idx", [("track_moving", [0, 1, 3, 4]), ("track_3d", range(6))])
def test_observed_estimate_is_the_estimators_and_truth_stays_in_info(task, idx):
    env = envs.load(task, random=0)
    env.reset()
    for _ in range(10):
        ts = env.step(np.zeros(4))
    obs = ts.observation
    est = env.physics.rollout.estimator.estimate()
    idx = list(idx)
    assert np.array_equal(obs["target_covariance"][np.ix_(idx, idx)], est.covariance)
    rest = np.ones((6, 6), bool)
    rest[np.ix_(idx, idx)] = False
    assert not obs["target_covariance"][rest].any()  # 2-D: the known z, vz are exact
    assert obs["target_velocity_w"].tolist() == list(est.velocity_w)
    assert obs["track_status"].tolist() == [0.0, 1.0, 0.0, 0.0, 0.0]  # tracking
    info = env.task.info(env.physics)
    truth = info["target_truth_position_w"]
    assert not np.array_equal(obs["target_position_w"], truth)  # an estimate, not the truth
    assert np.linalg.norm(obs["target_position_w"] - truth) < 10.0  # ... of this target


# ----------------------------------------------------------------------------- worlds, fleets
def test_each_episode_flies_its_scenarios_world():
    """The rotor-speed model, the street and a fleet are the scenario's world: the env used
    to fly every episode on the default one (the rotor model silently dropped, the street
    and the fleet a KeyError). One Simulation per distinct world, reused."""
    from standoff_mj.world.rotors import RotorSpeedModel
    from standoff_mj.world.scenes import scenario_world

    env = StandoffTrackingEnv(("paper-2d-moving", "paper-2d-moving-turbulent", "occluded-street"))
    seen = {}
    for seed in range(12):
        env.reset(seed=seed)
        s = env.scenario
        sim = env.physics.sim
        assert sim.model.nbody == scenario_world(s).nbody, s.name
        assert (sim.rotors is not None) == (s.rotors.model == "speed"), s.name
        if s.rotors.model == "speed":
            assert any(isinstance(w, RotorSpeedModel) for w in env.rollout.world)
        assert seen.setdefault(s.name, sim) is sim  # built once, reused
    assert len(seen) == 3


def test_the_policy_flies_the_chosen_vehicle_of_a_fleet():
    """vehicle = 2 of coop-2d-moving: the observation is vehicle 2's, the action flies it
    (a hover command stops it) while vehicles 0 and 1 fly our coordinated law; the
    coordinator's speed for it is offered on its block."""
    env = StandoffTrackingEnv(("coop-2d-moving",), vehicle=2, normalize_actions=False,
                              scenario_seed=0)  # fmt: skip
    obs, info = env.reset(seed=0)
    ro = env.rollout
    assert np.array_equal(obs["own_position_w"], ro.chains[2].tick_state().position_w)
    assert np.array_equal(info["fleet_position_w"][2], obs["own_position_w"])
    assert info["vehicle"] == 2
    for _ in range(100):  # 4 s of "hold still" (velocity 0, yaw rate 0)
        obs, _, term, trunc, info = env.step(np.zeros(4))
        assert not (term or trunc)
    speeds = [float(np.linalg.norm(c.tick_state().velocity_w[:2])) for c in ro.chains]
    # From 20 m/s at up to g tan(45 deg) ~ 9.8 m/s^2 the loop stops in ~2 s; the velocity
    # loop's 1.6/s settles the rest well inside 4 s. The others orbit at ~20 m/s.
    assert speeds[2] < 0.5 and min(speeds[:2]) > 15.0, speeds
    assert np.array_equal(obs["own_position_w"], info["fleet_position_w"][2])
    assert math.isfinite(ro.chains[2].guidance.speed)  # the coordinator's, not flown


def test_a_vehicle_the_episode_does_not_have_is_named():
    with pytest.raises(ValueError, match=r"TaskConfig.vehicle must be an int >= 0, got -1"):
        StandoffTrackingEnv(("coop-2d-moving",), vehicle=-1)
    env = StandoffTrackingEnv(("paper-2d-moving",), vehicle=1)
    with pytest.raises(ValueError, match=r"TaskConfig.vehicle = 1 but scenario "
                       r"'paper-2d-moving' has vehicles.count = 1"):  # fmt: skip
        env.reset(seed=0)


def test_build_rollout_refuses_a_sim_without_the_scenarios_vehicle():
    with pytest.raises(ValueError, match=r"rotors.model = 'speed'"):
        build_rollout(sc.load("paper-2d-moving-turbulent"), sim=Simulation())
    with pytest.raises(ValueError, match=r"fewer vehicles than vehicles.count = 3"):
        build_rollout(sc.load("coop-2d-moving"), sim=Simulation())
