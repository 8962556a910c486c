"""Minari export: what ``minari.load_dataset`` reads back is the environments' episodes step for step, fault
labels included; the command line writes the same; bad arguments raise ValueError naming them."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

minari = pytest.importorskip("minari")
pytest.importorskip("pyarrow")

from ema_env.cli import main  # noqa: E402
from ema_env.data.minari_export import export_minari  # noqa: E402
from ema_env.envs import ENV_IDS  # noqa: E402
from ema_env.faults import FAULT_CLASSES, SEVERITY_UNITS  # noqa: E402
from ema_env.kernel import CHANNELS  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parent.parent
FD, FTC = ENV_IDS
DURATION_S = 0.05
N_STEPS = 50                                     # 0.05 s at the default 1 ms period
KWARGS = {"duration_s": DURATION_S, "faults": {"fault_probability": 1.0}}   # onset at 5-35 ms: labels flip
LABELS = ("fault_class_id", "target_class_id", "fault_active", "fault_severity", "fault_severity_si",
          "fault_onset_s", "time_s", "episode_seed", "diverged", "ambient_temperature_degc")
STRINGS = ("fault_class_name", "fault_severity_unit", "jam_kind")


@pytest.fixture(autouse=True)
def default_root(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Minari's default folder for every test, so that nothing is written under the home directory."""
    root = tmp_path / "default"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return root


def _load(dataset_id: str, root: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return minari.load_dataset(dataset_id)


def _replay(env_id: str, kwargs: dict, seed: int, actions: np.ndarray) -> dict[str, np.ndarray]:
    """The env reset with ``seed`` and stepped with ``actions``: observations, rewards and infos as arrays."""
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=seed)
    observations, rewards, infos = [obs], [], [info]
    done = False
    for a in actions:
        assert not done
        a = int(a) if isinstance(env.action_space, gym.spaces.Discrete) else np.asarray(a, np.float32)
        obs, reward, terminated, truncated, info = env.step(a)
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        done = terminated or truncated
    assert done
    out = {key: np.array([i[key] for i in infos]) for key in infos[0]}
    out["observations"] = np.array(observations)
    out["rewards"] = np.array(rewards)
    return out


def _check_episodes_are_the_envs(dataset, env_id: str, kwargs: dict, seed: int) -> list[np.ndarray]:
    """Every episode of ``dataset`` equals the env's episode from ``reset(seed=seed + k)`` under its actions;
    the ``target_class_id`` of each episode."""
    metadata = list(dataset.storage.get_episode_metadata(range(dataset.total_episodes)))
    targets = []
    for k, ep in enumerate(dataset.iterate_episodes()):
        assert metadata[k]["seed"] == seed + k
        ref = _replay(env_id, kwargs, seed + k, ep.actions)
        np.testing.assert_array_equal(ep.observations, ref["observations"])
        np.testing.assert_array_equal(ep.rewards, ref["rewards"])
        for key in LABELS + ("true_channels",):
            assert ep.infos[key].shape == ref[key].shape, key
            np.testing.assert_array_equal(ep.infos[key], ref[key], err_msg=key)
        for key in STRINGS:
            assert ep.infos[key].tolist() == ref[key].tolist(), key
        assert ep.infos["true_channels"].shape == (len(ep.rewards) + 1, len(CHANNELS))
        assert ep.infos["fault_class_id"].dtype.kind == "i" and ep.infos["fault_active"].dtype == bool
        assert bool(ep.truncations[-1]) and not ep.terminations.any()
        targets.append(ep.infos["target_class_id"])
    return targets


def test_fault_detection_zero_policy_reads_back(tmp_path: Path, default_root: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    data = tmp_path / "data"
    written = export_minari("ema/fd-zero-v0", FD, n_episodes=3, policy="zero", seed=11, env_kwargs=KWARGS,
                            data_path=data, author="EMA bench")
    assert os.environ["MINARI_DATASETS_PATH"] == str(default_root)     # restored after the call
    assert not default_root.joinpath("ema").exists()
    assert written.total_episodes == 3

    ds = _load("ema/fd-zero-v0", data, monkeypatch)
    assert len(ds) == 3 and ds.total_steps == 3 * N_STEPS
    obs_dim = gym.make(FD, **KWARGS).observation_space.shape[0]
    for ep in ds.iterate_episodes():
        assert ep.observations.shape == (N_STEPS + 1, obs_dim) and ep.observations.dtype == np.float32
        assert ep.actions.shape == (N_STEPS,) and ep.actions.dtype.kind == "i"
        assert np.all(ep.actions == 0)
        assert ep.infos["time_s"].shape == (N_STEPS + 1,)
    targets = _check_episodes_are_the_envs(ds, FD, KWARGS, seed=11)
    assert any(t[0] == 0 and t[-1] > 0 for t in targets)          # the labels do change within an episode

    meta = ds.storage.metadata
    assert meta["ema_env"]["fault_classes"] == list(FAULT_CLASSES)
    assert meta["ema_env"]["severity_units"] == list(SEVERITY_UNITS)
    assert meta["ema_env"]["true_channel_names"] == list(CHANNELS)
    assert meta["ema_env"]["episode_seeds"] == [11, 12, 13]
    assert meta["author"] == {"EMA bench"}
    assert all(name in meta["description"] for name in FAULT_CLASSES)
    env = ds.recover_environment()
    assert env.spec.id == FD and env.spec.kwargs == KWARGS


def test_fault_tolerant_control_random_policy_is_seeded(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    data = tmp_path / "data"
    export_minari("ema/ftc-random-v0", FTC, n_episodes=3, policy="random", seed=3, env_kwargs=KWARGS,
                  data_path=data)
    export_minari("ema/ftc-random-v1", FTC, n_episodes=3, policy="random", seed=3, env_kwargs=KWARGS,
                  data_path=data)
    ds = _load("ema/ftc-random-v0", data, monkeypatch)
    again = minari.load_dataset("ema/ftc-random-v1")
    assert len(ds) == 3
    obs_dim = gym.make(FTC, **KWARGS).observation_space.shape[0]
    for ep, ep2 in zip(ds.iterate_episodes(), again.iterate_episodes(), strict=True):
        assert ep.observations.shape == (N_STEPS + 1, obs_dim) and ep.observations.dtype == np.float32
        assert ep.actions.shape == (N_STEPS, 1) and ep.actions.dtype == np.float32
        assert np.all(np.abs(ep.actions) <= 1.0) and np.ptp(ep.actions) > 0.0
        np.testing.assert_array_equal(ep.actions, ep2.actions)            # same seed, same actions
        for key in ("cost_tracking", "cost_energy", "cost_saturation"):
            assert ep.infos[key].shape == (N_STEPS + 1,)
    _check_episodes_are_the_envs(ds, FTC, KWARGS, seed=3)


def test_callable_policy_sees_obs_and_info(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    seen = []

    def oracle(obs: np.ndarray, info: dict) -> int:
        seen.append(obs.shape)
        return info["target_class_id"]

    export_minari("ema/fd-oracle-v0", FD, n_episodes=2, policy=oracle, seed=5, env_kwargs=KWARGS,
                  data_path=tmp_path)
    ds = _load("ema/fd-oracle-v0", tmp_path, monkeypatch)
    assert len(seen) == 2 * N_STEPS
    for ep in ds.iterate_episodes():
        np.testing.assert_array_equal(ep.actions, ep.infos["target_class_id"][:-1])
    assert ds.storage.metadata["ema_env"]["policy"].endswith("oracle")


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"n_episodes": 0}, "n_episodes"),
    ({"n_episodes": -1}, "n_episodes"),
    ({"n_episodes": True}, "n_episodes"),
    ({"n_episodes": 2.0}, "n_episodes"),
    ({"policy": "greedy"}, "policy"),
    ({"policy": 3}, "policy"),
    ({"env_id": "CartPole-v1"}, "env_id"),
    ({"dataset_id": "fd"}, "dataset_id"),
    ({"dataset_id": "../fd-v0"}, "dataset_id"),
    ({"seed": -1}, "seed"),
    ({"env_kwargs": [("duration_s", 0.05)]}, "env_kwargs"),
    ({"env_kwargs": {"duration_sec": 0.05}}, "env_kwargs"),
    ({"env_kwargs": {"duration_s": -1.0}}, "duration_s"),
    ({"data_path": 3}, "data_path"),
])
def test_bad_arguments_raise_value_error_naming_them(tmp_path: Path, kwargs: dict, name: str) -> None:
    args = {"dataset_id": "ema/bad-v0", "env_id": FD, "n_episodes": 1, "policy": "zero",
            "env_kwargs": {"duration_s": 0.01}, "data_path": tmp_path / "data", **kwargs}
    with pytest.raises(ValueError, match=name):
        export_minari(**args)
    assert not (tmp_path / "data" / "ema" / "bad-v0").exists()


def test_existing_dataset_and_failed_export(tmp_path: Path) -> None:
    export_minari("ema/fd-once-v0", FD, n_episodes=1, env_kwargs={"duration_s": 0.01}, data_path=tmp_path)
    with pytest.raises(ValueError, match="dataset_id .* already exists"):
        export_minari("ema/fd-once-v0", FD, n_episodes=1, env_kwargs={"duration_s": 0.01}, data_path=tmp_path)
    with pytest.raises(ValueError, match="action"):          # the env refuses the policy's action
        export_minari("ema/fd-broken-v0", FD, n_episodes=2, policy=lambda obs, info: 7,
                      env_kwargs={"duration_s": 0.01}, data_path=tmp_path)
    assert not (tmp_path / "ema" / "fd-broken-v0").exists()     # nothing half-written is left


def test_command_line_writes_the_same_dataset(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    root = tmp_path / "cli"
    env = {**os.environ, "MINARI_DATASETS_PATH": str(root),
           "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO_ROOT), os.environ.get("PYTHONPATH")]))}
    run = subprocess.run([sys.executable, "-m", "ema_env", "export-minari", "ema/cli-ftc-v0", "--env", FTC,
                          "--episodes", "2", "--policy", "random", "--seed", "4", "--duration-s", "0.02"],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "ema/cli-ftc-v0, 2 episodes, 40 steps" in run.stdout
    assert main(["export-minari", "ema/cli-ftc-v1", "--env", FTC, "--episodes", "2", "--policy", "random",
                 "--seed", "4", "--duration-s", "0.02", "--data-path", str(root)]) == 0
    ds = _load("ema/cli-ftc-v0", root, monkeypatch)
    same = minari.load_dataset("ema/cli-ftc-v1")
    assert len(ds) == 2 and ds.total_steps == 40
    for ep, ep2 in zip(ds.iterate_episodes(), same.iterate_episodes(), strict=True):
        np.testing.assert_array_equal(ep.actions, ep2.actions)
        np.testing.assert_array_equal(ep.observations, ep2.observations)
        np.testing.assert_array_equal(ep.infos["target_class_id"], ep2.infos["target_class_id"])
    _check_episodes_are_the_envs(ds, FTC, {"duration_s": 0.02}, seed=4)


def test_command_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                             monkeypatch: pytest.MonkeyPatch) -> None:
    base = ["export-minari", "ema/x-v0", "--data-path", str(tmp_path)]
    assert main(base + ["--episodes", "0"]) == 2
    assert main(base + ["--policy", "greedy"]) == 2
    assert main(base + ["--seed", "-1"]) == 2
    capsys.readouterr()
    assert main(["export-minari", "fd", "--data-path", str(tmp_path)]) == 1
    assert "dataset_id" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "minari", None)            # as if minari were not installed
    assert main(base) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'ema-env[minari]'" in err
    assert not (tmp_path / "ema").exists()
