"""The single environments: API checkers generated from the registry, seeding, info, pickling, bad input."""

from __future__ import annotations

import copy
import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence

import ema_env
from ema_env.envs import ENV_IDS, EpisodeDistribution, FaultDetectionEnv, FaultTolerantControlEnv, true_channel
from ema_env.envs.engine import FTC_INFO_KEYS, INFO_KEYS
from ema_env.sensors import MEASURED_CHANNELS, SensorModel

REGISTERED = sorted(env_id for env_id in gym.registry if env_id.startswith("ema_env/"))
SHORT = {"duration_s": 0.2}


def _fresh(env_id: str, **kwargs) -> gym.Env:
    return gym.make(env_id, **{**SHORT, **kwargs})


def _rollout(env: gym.Env, seed: int, n_steps: int, action_seed: int = 0) -> list:
    env.action_space.seed(action_seed)
    steps = [env.reset(seed=seed)]
    for _ in range(n_steps):
        out = env.step(env.action_space.sample())
        steps.append(out)
        if out[2] or out[3]:
            steps.append(env.reset())
    return steps


def test_ids_registered_with_vector_entry_points():
    assert set(ENV_IDS) <= set(REGISTERED) and len(REGISTERED) >= 2
    for env_id in REGISTERED:
        spec = gym.spec(env_id)
        assert spec.vector_entry_point is not None
        assert spec.nondeterministic is False


@pytest.mark.parametrize("env_id", REGISTERED)
def test_gymnasium_check_env(env_id):
    env = _fresh(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert not [str(w.message) for w in caught]


@pytest.mark.parametrize("env_id", REGISTERED)
def test_sb3_check_env(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(_fresh(env_id).unwrapped, warn=True)
    assert not [str(w.message) for w in caught]


@pytest.mark.parametrize("env_id", REGISTERED)
def test_spaces(env_id):
    env = _fresh(env_id)
    space = env.observation_space
    assert isinstance(space, gym.spaces.Box) and space.dtype == np.float32 and len(space.shape) == 1
    assert np.all(space.low == -space.high) and np.all(np.isfinite(space.high))
    if "Detection" in env_id:
        assert env.action_space == gym.spaces.Discrete(5)
    else:
        assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)


@pytest.mark.parametrize("env_id", REGISTERED)
def test_same_seed_same_episode(env_id):
    a = _rollout(_fresh(env_id), seed=11, n_steps=260)       # past an episode end (200 steps)
    b = _rollout(_fresh(env_id), seed=11, n_steps=260)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert data_equivalence(x, y, exact=True)


@pytest.mark.parametrize("env_id", REGISTERED)
def test_later_resets_continue_one_stream(env_id):
    env = _fresh(env_id)
    seeds = [env.reset(seed=5)[1]["episode_seed"]] + [env.reset()[1]["episode_seed"] for _ in range(3)]
    assert len(set(seeds)) == 4
    again = _fresh(env_id)
    assert [again.reset(seed=5)[1]["episode_seed"]] + [again.reset()[1]["episode_seed"] for _ in range(3)] == seeds
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(5)))
    assert seeds[0] == int(rng.integers(0, 2**63 - 1))           # drawn from np_random seeded as Gymnasium does


def test_different_seeds_give_different_fault_draws():
    env = _fresh("ema_env/FaultDetection-v0")
    draws = set()
    for seed in range(24):
        info = env.reset(seed=seed)[1]
        draws.add((info["fault_class_id"], info["fault_onset_s"], info["ambient_temperature_degc"]))
    assert len(draws) == 24
    classes = {d[0] for d in draws}
    assert classes == set(range(5))


@pytest.mark.parametrize("env_id", REGISTERED)
def test_no_global_numpy_rng(env_id):
    np.random.seed(1234)  # noqa: NPY002  (the legacy global generator must stay untouched)
    before = np.random.get_state()  # noqa: NPY002
    env = _fresh(env_id)
    _rollout(env, seed=None, n_steps=250)
    _rollout(env, seed=3, n_steps=10)
    after = np.random.get_state()  # noqa: NPY002
    assert before[0] == after[0] and np.array_equal(before[1], after[1]) and before[2:] == after[2:]


def test_episode_regenerates_from_its_seed():
    env = _fresh("ema_env/FaultDetection-v0")
    info = env.reset(seed=9)[1]
    ep = env.unwrapped.episode
    cfg = env.unwrapped.config
    again = EpisodeDistribution().sample(info["episode_seed"], cfg.duration_s, cfg.params)
    assert again.fault == ep.fault and again.params == ep.params
    t = np.linspace(0.0, cfg.duration_s, 50)
    assert np.array_equal(again.mission.command_m(t), ep.mission.command_m(t))
    replay = _fresh("ema_env/FaultDetection-v0")
    obs = replay.reset(options={"episode_seed": info["episode_seed"]})[0]
    assert np.array_equal(obs, env.reset(seed=9)[0])


def test_component_streams_are_independent():
    """Changing the fault distribution leaves the mission and the operating conditions of an episode as
    they were."""
    cfg = _fresh("ema_env/FaultDetection-v0").unwrapped.config
    a = EpisodeDistribution().sample(77, cfg.duration_s, cfg.params)
    b = EpisodeDistribution(faults=ema_env.faults.FaultDistribution(fault_probability=0.0)).sample(
        77, cfg.duration_s, cfg.params)
    assert b.fault is None
    t = np.linspace(0, 0.2, 11)
    assert np.array_equal(a.mission.command_m(t), b.mission.command_m(t)) and a.params == b.params
    assert a.ambient_temperature_degc == b.ambient_temperature_degc


@pytest.mark.parametrize("env_id", REGISTERED)
def test_info_has_the_same_keys_at_every_step(env_id):
    env = _fresh(env_id)
    expected = set(INFO_KEYS) | (set(FTC_INFO_KEYS) if "Control" in env_id else set())
    steps = _rollout(env, seed=2, n_steps=230)
    for out in steps:
        info = out[-1]
        assert set(info) == expected
        assert isinstance(info["fault_class_id"], int) and isinstance(info["target_class_id"], int)
        assert isinstance(info["fault_active"], bool) and isinstance(info["diverged"], bool)
        assert isinstance(info["fault_class_name"], str) and isinstance(info["fault_severity_unit"], str)
        assert info["jam_kind"] in ema_env.faults.JAM_KINDS
        assert (info["jam_kind"] == "none") == (info["fault_class_name"] != "jam")
        assert 0.0 <= info["fault_severity"] <= 1.0
        floats = ("time_s", "fault_severity", "fault_severity_si", "fault_onset_s", "ambient_temperature_degc")
        assert all(type(info[k]) is float for k in floats)          # Python scalars, not numpy ones
        true = info["true_channels"]
        assert true.dtype == np.float64 and true.shape == (len(ema_env.CHANNELS),) and np.all(np.isfinite(true))
        assert true_channel(info, "x_surface_m") == true[ema_env.CHANNELS.index("x_surface_m")]
        assert type(info["episode_seed"]) is int
        assert info["target_class_id"] == (info["fault_class_id"] if info["fault_active"] else 0)


def test_observation_is_the_normalised_measurement():
    env = gym.make("ema_env/FaultDetection-v0", duration_s=0.1, sensors=SensorModel.ideal(), window_length=3,
                   window_stride=2, channels=("x_surface_m", "torque_motor_nm", "tracking_error_m",
                                              "transmission_deflection_m", "ambient_temperature_degc"))
    obs, info = env.reset(seed=4)
    assert obs.shape == (15,)
    history = [info]
    for _ in range(60):
        obs, _, _, _, info = env.step(0)
        history.append(info)
        dec = env.unwrapped.decode_observation(obs)
        for w, lag in enumerate((4, 2, 0)):            # oldest first, 2 samples apart
            past = history[max(len(history) - 1 - lag, 0)]
            true = {name: true_channel(past, name) for name in ("x_surface_m", "torque_motor_nm", "position_command_m",
                                                                 "x_motor_m")}
            np.testing.assert_allclose(dec["x_surface_m"][w], true["x_surface_m"], atol=2e-8)
            np.testing.assert_allclose(dec["torque_motor_nm"][w], true["torque_motor_nm"], atol=1e-6)
            np.testing.assert_allclose(dec["tracking_error_m"][w], true["position_command_m"] - true["x_surface_m"],
                                       atol=1e-8)
            np.testing.assert_allclose(dec["transmission_deflection_m"][w], true["x_motor_m"] - true["x_surface_m"],
                                       atol=1e-9)
            np.testing.assert_allclose(dec["ambient_temperature_degc"][w], past["ambient_temperature_degc"],
                                       atol=1e-5)


def test_sensor_model_noise_and_quantisation():
    model = SensorModel(noise_std={"x_surface_m": 1e-5}, resolution={"x_surface_m": 2e-6})
    true = np.zeros((4, len(MEASURED_CHANNELS)))
    true[:, 1] = [0.0, 1.1e-6, 0.01, -0.02]
    z = np.zeros_like(true)
    z[:, 1] = [0.0, 0.0, 0.6, -1.0]
    m = model.measure(true, z)
    np.testing.assert_allclose(m[:, 1], [0.0, 2e-6, 0.010006, -0.02001], atol=1e-12)
    assert np.all(np.abs(m[:, 1] / 2e-6 - np.rint(m[:, 1] / 2e-6)) < 1e-6)
    np.testing.assert_array_equal(SensorModel.ideal().measure(true, np.ones_like(true)), true)
    with pytest.raises(ValueError, match="noise_std"):
        SensorModel(noise_std={"force_friction_n": 1.0})
    with pytest.raises(ValueError, match="resolution"):
        SensorModel(resolution={"x_surface_m": -1.0})


def test_sensors_only_measurable_channels():
    """No force, friction, jam, backlash or stuck signal can be observed."""
    hidden = {"force_transmitted_n", "force_friction_n", "force_external_n", "jam_force_n", "backlash_effective_m",
              "rotor_stuck", "compliance_deformation_m", "power_friction_w"}
    for name in hidden:
        with pytest.raises(ValueError, match="channels"):
            gym.make("ema_env/FaultDetection-v0", channels=(name,))


@pytest.mark.parametrize("env_id", REGISTERED)
def test_pickle_and_copy(env_id):
    env = _fresh(env_id)
    env.reset(seed=8)
    env.action_space.seed(3)
    for _ in range(40):
        env.step(env.action_space.sample())
    clones = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    actions = [env.action_space.sample() for _ in range(30)]
    ref = [env.step(a) for a in actions]
    for clone in clones:
        assert data_equivalence([clone.step(a) for a in actions], ref, exact=True)
    assert data_equivalence(pickle.loads(pickle.dumps(env.unwrapped)).reset(seed=1), env.reset(seed=1), exact=True)


@pytest.mark.parametrize("action", [5, -1, 1.0, True, None, "1", np.array([1, 2]), np.array(1.5), np.float64(np.nan)])
def test_fd_bad_actions(action):
    env = _fresh("ema_env/FaultDetection-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


@pytest.mark.parametrize("action", [np.array([1.5], np.float32), np.array([np.nan], np.float32),
                                    np.zeros(2, np.float32), np.zeros((1, 1), np.float32), 0.5, None, "a", [np.inf],
                                    np.array([True])])
def test_ftc_bad_actions(action):
    env = _fresh("ema_env/FaultTolerantControl-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_good_action_forms_accepted():
    fd = _fresh("ema_env/FaultDetection-v0")
    fd.reset(seed=0)
    for a in (0, np.int64(2), np.array(3), np.int32(4)):
        fd.step(a)
    ftc = _fresh("ema_env/FaultTolerantControl-v0")
    ftc.reset(seed=0)
    for a in (np.array([0.5], np.float32), np.array([-1.0]), [0.25], (1.0,)):
        ftc.step(a)


@pytest.mark.parametrize("env_id", REGISTERED)
def test_step_needs_reset(env_id):
    env = gym.make(env_id, duration_s=0.003, disable_env_checker=True).unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        env.step(env.action_space.sample())
    env.reset(seed=0)
    for _ in range(3):
        out = env.step(env.action_space.sample())
    assert out[3] and not out[2]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(env.action_space.sample())


BAD_COMMON = [
    ("duration_s", -1.0), ("duration_s", math.nan), ("duration_s", 0.0105), ("dt_s", 3e-4), ("dt_s", 0.0),
    ("level", "bogus"), ("level", "advanced"), ("params", "paper"), ("mission", {"bogus": 1}),
    ("mission", {"amplitude_m": (0.01, 0.2)}), ("mission", {"kinds": ("loop",)}), ("mission", 3),
    ("faults", {"fault_probability": 2.0}), ("faults", {"class_weights": (0, 0, 0, 0)}),
    ("faults", {"wear_backlash_m": (0.0, 1e-3)}), ("conditions", {"friction_tolerance": 1.5}),
    ("conditions", {"ambient_temperature_degc": (30.0, 20.0)}), ("sensors", {"noise_std": {"x_surface_m": -1}}),
    ("sensors", "ideal"), ("channels", ()), ("channels", "x_surface_m"), ("channels", ("x_surface_m", "x_surface_m")),
    ("channels", ("force_friction_n",)), ("window_length", 0), ("window_length", 2.0), ("window_stride", True),
    ("obs_clip", 0.0),
]
BAD_FD = [("sample_period_s", 0.0), ("decision_period_s", 0.0015), ("false_alarm_cost", -1.0),
          ("wrong_isolation_cost", math.inf)]
BAD_FTC = [("control_period_s", -1e-3), ("action_mode", "torque"), ("max_torque_correction_nm", 0.0),
           ("overtemperature_degc", math.nan), ("tracking_weight", -1.0), ("tracking_error_scale_m", 0.0)]


@pytest.mark.parametrize("env_id,name,value", [("ema_env/FaultDetection-v0", n, v) for n, v in BAD_COMMON + BAD_FD]
                         + [("ema_env/FaultTolerantControl-v0", n, v) for n, v in BAD_COMMON + BAD_FTC])
def test_bad_kwargs_raise_value_error_naming_them(env_id, name, value):
    with pytest.raises(ValueError, match=name.split("_")[0]):
        gym.make(env_id, **{name: value})


def test_constructor_validates_render_mode():
    for cls in (FaultDetectionEnv, FaultTolerantControlEnv):
        with pytest.raises(ValueError, match="render_mode"):
            cls(render_mode="human")


def test_unknown_kwarg_is_rejected():
    with pytest.raises(TypeError, match="action_mode"):
        gym.make("ema_env/FaultDetection-v0", action_mode="full")


def test_ablation_levels_without_faults():
    for level in ("functional", "basic", "advanced"):
        env = gym.make("ema_env/FaultTolerantControl-v0", duration_s=0.05, level=level,
                       faults={"fault_probability": 0.0})
        env.reset(seed=0)
        for _ in range(50):
            out = env.step(np.zeros(1, np.float32))
        assert out[3] and out[-1]["fault_class_id"] == 0


@pytest.mark.parametrize("env_id", REGISTERED)
def test_render_rgb_array(env_id):
    env = gym.make(env_id, duration_s=0.4, render_mode="rgb_array",
                   faults={"fault_probability": 1.0, "class_weights": (1, 0, 0, 0), "onset_fraction": (0.2, 0.3)})
    env.reset(seed=1)
    for _ in range(200):
        env.step(env.action_space.sample())
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (480, 640, 3)
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 20                 # lines, text and axes are drawn
    collected = gym.wrappers.RenderCollection(gym.make(env_id, duration_s=0.01, render_mode="rgb_array"))
    collected.reset(seed=0)
    collected.step(collected.action_space.sample())
    frames = collected.render()
    assert len(frames) == 2 and all(f.shape == (480, 640, 3) for f in frames)


def test_docstrings_follow_gymnasium_sections():
    for cls in (FaultDetectionEnv, FaultTolerantControlEnv):
        for section in ("## Description", "## Action Space", "## Observation Space", "## Rewards", "## Starting State",
                        "## Episode End", "## Arguments", "## Version History"):
            assert section in cls.__doc__, (cls.__name__, section)


def test_missions_stay_inside_the_envelope():
    from ema_env.missions import MissionDistribution
    params = ema_env.EMAParams.paper()
    dist = MissionDistribution()
    t = np.arange(10001) * 1e-3
    kinds = set()
    for seed in range(60):
        m = dist.sample(np.random.default_rng(seed), 10.0, params.max_speed_m_s, params.stops.half_stroke_m)
        kinds.add(m.kind)
        cmd = m.command_m(t)
        limit = params.stops.half_stroke_m - dist.stop_clearance_m            # 10 mm inside the end-stops
        assert np.abs(cmd).max() <= limit and abs(cmd[0]) < 1e-12 or m.kind == "steps"
        assert np.abs(cmd).max() <= dist.amplitude_m[1] + 1e-12
        if m.kind != "steps":
            assert np.abs(np.diff(cmd)).max() / 1e-3 <= dist.max_speed_fraction * params.max_speed_m_s * 1.001
        load = np.abs(m.air_load.force_n(t, cmd)).max()
        assert load <= 2.0 / 3.0 * params.max_force_n + 5000.0 * 0.5      # rare overlapping gusts aside
    assert kinds == set(dist.kinds)


def test_compiled_profiles_match_the_mission_profiles():
    from ema_env.envs.profiles import compile_profile, profile_value
    from ema_env.missions import MissionDistribution
    dist = MissionDistribution(hold_s=(0.05, 0.5), gust_rate_per_s=3.0)   # many localised terms
    k = np.concatenate([np.arange(0, 5000), np.arange(5000, 10001, 3)])   # consecutive, then skipping samples
    t = k * 1e-3
    for seed in range(24):
        m = dist.sample(np.random.default_rng(seed), 10.0, 0.127, 0.06)
        for profile in (m.command_m, m.air_load.profile):
            periodic, local, limit, fade_end_s = compile_profile(profile, 1e-3)
            table = np.concatenate([periodic, local])
            cursor, settled, values = 0, 0.0, []
            for ki, ti in zip(k.tolist(), t.tolist(), strict=True):
                v, cursor, settled = profile_value(table, len(periodic), len(local), cursor, settled, limit,
                                                   fade_end_s, ti, ki)
                values.append(v)
            ref = profile(t)
            np.testing.assert_allclose(values, ref, rtol=0.0, atol=1e-11 * max(np.abs(ref).max(), 1e-3))
            # every term whose predecessors (by start) have all ended is settled, no longer evaluated
            assert cursor == np.sum(np.maximum.accumulate(local[:, 2]) <= t[-1]) if len(local) else cursor == 0


def test_sensor_noise_stream_is_standard_normal():
    from ema_env.envs.profiles import standard_normal_pair
    z = np.array([standard_normal_pair(123456789, k) for k in range(20000)])
    assert abs(z.mean()) < 0.02 and abs(z.std() - 1.0) < 0.02
    assert abs(np.corrcoef(z[:, 0], z[:, 1])[0, 1]) < 0.03 and abs(np.corrcoef(z[:-1, 0], z[1:, 0])[0, 1]) < 0.03
    assert standard_normal_pair(1, 5) == standard_normal_pair(1, 5) != standard_normal_pair(2, 5)
    kurtosis = np.mean(z[:, 0] ** 4)
    assert 2.85 < kurtosis < 3.15


@pytest.mark.parametrize("env_id", REGISTERED)
def test_numerical_blowup_terminates_cleanly(env_id):
    """An integration step far beyond RK4's stability limit (~7e-4 s) makes the plant blow up: the episode
    terminates with ``info["diverged"]``, finite observations and the last finite true state."""
    env = gym.make(env_id, dt_s=1e-3, duration_s=1.0)
    env.action_space.seed(0)
    obs, info = env.reset(seed=0)
    for _ in range(1000):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(info["true_channels"]))
        if terminated or truncated:
            break
    assert terminated and not truncated and info["diverged"]
    assert 0.0 == reward if "Control" in env_id else -1.0 <= reward <= 0.0
    obs, info = env.reset()
    assert not info["diverged"]
