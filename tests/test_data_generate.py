"""Dataset generation: a dataset episode is an environment episode bit for bit; the bytes do not depend on the
workers or the scheduler; a killed run resumes; another recipe's dataset is refused; labels, twins and
detectability agree with the episodes table."""

from __future__ import annotations

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pyarrow.parquet as pq
import pytest

import ema_env  # noqa: F401
from ema_env.data import store
from ema_env.data.generate import generate, plan_shards
from ema_env.data.recipe import SPLITS, load_recipe

ROOT = Path(__file__).resolve().parent.parent
MINI = ROOT / "ema_env" / "data" / "recipes" / "ema-fdi-mini.toml"


def _checksums(root: Path) -> dict[str, str]:
    return {f["path"]: f["sha256"] for f in json.loads((root / "manifest.json").read_text())["files"]}


@pytest.fixture(scope="module")
def mini(mini_dataset) -> tuple:
    return mini_dataset


def _read(root: Path, kind: str, split: str) -> dict[str, np.ndarray]:
    """Every column of a split's files of one kind, as numpy arrays."""
    table = pq.read_table(sorted((root / kind / f"split={split}").glob("part-*.parquet")))
    return {name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names}


def _rows(table: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, np.ndarray]:
    return {k: v[mask] for k, v in table.items()}


def _matrix(table: dict[str, np.ndarray], names) -> np.ndarray:
    return np.column_stack([table[n] for n in names])


def test_a_dataset_episode_is_the_environment_episode_bit_for_bit(mini):
    """For the same episode seed, the stored measured channels are what the env measures before normalising
    them (its observations are their normalised float32, bit for bit), and the stored true channels are
    its info's."""
    recipe, root = mini
    episodes = _read(root, "episodes", "train")
    samples = _read(root, "samples", "train")
    true = _read(root, "true", "train")
    first_of_class = [int(np.flatnonzero(episodes["fault_class_id"] == c)[0])
                      for c in np.unique(episodes["fault_class_id"])]
    for e in first_of_class:                                                   # one episode of each class
        episode_id = episodes["episode_id"][e]
        plan = recipe.plan("train")[int(episodes["index"][e])]
        env = gym.make("ema_env/FaultDetection-v0", **recipe.env_kwargs("train", plan.class_id),
                       channels=recipe.channels, window_length=1, window_stride=1)
        obs, info = env.reset(options={"episode_seed": int(episodes["episode_seed"][e])})
        cfg = env.unwrapped.config
        rows = _rows(samples, samples["episode_id"] == episode_id)
        assert np.array_equal(rows["sample"], np.arange(rows["sample"].size))
        stored = _matrix(rows, recipe.channels)
        expected = np.clip((stored - cfg.channel_offsets) / cfg.channel_scales, -cfg.obs_clip,
                           cfg.obs_clip).astype(np.float32)
        true_rows = _matrix(_rows(true, true["episode_id"] == episode_id), ema_env.CHANNELS)
        k = 0
        while True:
            assert np.array_equal(obs, expected[k]), (episode_id, k)
            assert np.array_equal(info["true_channels"], true_rows[k]), (episode_id, k)
            assert rows["class_id"][k] == info["target_class_id"]
            obs, _, terminated, truncated, info = env.step(0)
            k += 1
            if terminated or truncated:
                break
        assert k + 1 == rows["sample"].size and not episodes["diverged"][e]


def test_counts_classes_labels_and_twins_agree_with_the_recipe(mini):
    recipe, root = mini
    manifest = json.loads((root / "manifest.json").read_text())
    assert store.verify(root) == []
    n_faulty = n_detectable = 0
    for split in SPLITS:
        episodes = _read(root, "episodes", split)
        ids = episodes["episode_id"]
        assert ids.size == len(recipe.plan(split)) == manifest["splits"][split]["episodes"]
        assert np.unique(ids).size == ids.size
        names, counts = np.unique(episodes["fault_class_name"], return_counts=True)
        assert dict(zip(names.tolist(), counts.tolist(), strict=True)) == {
            k: v for k, v in recipe.class_counts(split).items() if v}
        samples = _read(root, "samples", split)
        twins = _read(root, "twins", split)
        assert samples["episode_id"].size == episodes["n_samples"][0] * ids.size
        assert set(twins["episode_id"].tolist()) == set(ids[episodes["fault_class_id"] > 0].tolist())
        for e, episode_id in enumerate(ids):
            cls, onset = int(episodes["fault_class_id"][e]), episodes["fault_onset_s"][e]
            rows = _rows(samples, samples["episode_id"] == episode_id)
            active = rows["time_s"] >= (onset if cls else np.inf)
            assert np.array_equal(rows["fault_active"], active)
            assert np.array_equal(rows["class_id"], np.where(active, cls, 0))
            assert rows["severity"].max() <= episodes["severity"][e] + 1e-12
            detectable = episodes["detectable_from_s"][e]
            if cls == 0:
                assert np.isnan(detectable)
                continue
            n_faulty += 1
            if not np.isnan(detectable):
                n_detectable += 1
                assert detectable >= onset - 1e-12
            twin = _rows(twins, twins["episode_id"] == episode_id)
            before = rows["time_s"] < onset - 1e-3                       # identical until the fault acts
            assert np.array_equal(_matrix(rows, recipe.channels)[before], _matrix(twin, recipe.channels)[before])
            assert (twin["class_id"] == 0).all()
    assert n_detectable >= n_faulty // 2                                 # most faults leave a trace


def test_the_bytes_do_not_depend_on_the_workers_or_the_scheduler(mini, tmp_path):
    recipe, root = mini
    reference = _checksums(root)
    generate(recipe, tmp_path / "two", workers=2, progress=False, recipe_text=MINI.read_text())
    assert _checksums(tmp_path / "two") == reference
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        generate(recipe, tmp_path / "dask", scheduler=cl.scheduler_address, progress=False,
                 recipe_text=MINI.read_text())
    assert _checksums(tmp_path / "dask") == reference


def test_a_killed_run_resumes_without_duplicates(tmp_path):
    """A run killed (SIGKILL) after its first shard, then started again, ends with the bytes of a clean run:
    the mini recipe with one episode a shard, so that the kill lands mid-way."""
    text = re.sub(r"(?m)^shard_episodes = .*$", "shard_episodes = 1", MINI.read_text())
    recipe_path = tmp_path / "one-a-shard.toml"
    recipe_path.write_text(text)
    recipe = load_recipe(recipe_path)
    clean = tmp_path / "clean"
    generate(recipe, clean, workers=1, progress=False, recipe_text=text)
    out = tmp_path / "resumed"
    command = [sys.executable, "-m", "ema_env", "generate", str(recipe_path), "--out", str(out), "--workers", "1",
               "--no-progress"]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    while not list((out / "shards").rglob("*.json")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (out / "manifest.json").exists()
    done = list((out / "shards").rglob("*.json"))
    assert 0 < len(done) < len(plan_shards(recipe))              # killed mid-way
    resumed = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    assert _checksums(out) == _checksums(clean)
    assert store.verify(out) == []
    ids = [i for split in SPLITS for i in _read(out, "episodes", split)["episode_id"].tolist()]
    assert len(ids) == len(set(ids)) == sum(len(recipe.plan(s)) for s in SPLITS)


def _dies_once_on_shard_1(recipe, spec):
    """A worker that kills its own process the first time it gets shard 1 of train (marker file: once)."""
    from ema_env.data.generate import shard_files
    marker = Path(os.environ["EMA_ENV_TEST_MARKER"])
    if spec.split == "train" and spec.shard == 1 and not marker.exists():
        marker.write_text("died")
        os._exit(1)
    return shard_files(recipe, spec)


def test_a_worker_that_dies_costs_only_its_shard(mini, tmp_path, monkeypatch):
    from ema_env.data import generate as generation
    recipe, root = mini
    monkeypatch.setenv("EMA_ENV_TEST_MARKER", str(tmp_path / "died"))
    written: dict = {}
    todo = generation.plan_shards(recipe)
    generation._run_local(recipe, todo, 2, lambda spec, files: written.setdefault(spec, files),
                          work=_dies_once_on_shard_1)
    assert (tmp_path / "died").exists()                            # a worker did die
    assert set(written) == set(todo)                               # every shard came back, once
    reference = {f["path"]: f["sha256"] for f in json.loads((root / "manifest.json").read_text())["files"]}
    for spec, files in written.items():
        for kind, (data, _) in files.items():
            assert hashlib.sha256(data).hexdigest() == reference[spec.relative(kind)]


def test_a_corrupt_shard_is_regenerated_on_resume(mini, tmp_path):
    recipe, root = mini
    out = tmp_path / "copy"
    generate(recipe, out, workers=1, progress=False, recipe_text=MINI.read_text())
    victim = sorted((out / "samples" / "split=train").glob("*.parquet"))[0]
    data = bytearray(victim.read_bytes())
    data[len(data) // 2] ^= 0xFF
    victim.write_bytes(bytes(data))
    assert any(str(victim.relative_to(out)) in p for p in store.verify(out))
    generate(recipe, out, workers=1, progress=False, recipe_text=MINI.read_text())
    assert store.verify(out) == [] and _checksums(out) == _checksums(root)


def test_another_recipes_dataset_is_refused_unless_overwrite(mini, tmp_path):
    recipe, root = mini
    out = tmp_path / "taken"
    generate(recipe.with_episodes(2), out, workers=1, progress=False)
    with pytest.raises(store.DatasetError, match="another dataset"):
        generate(recipe, out, workers=1, progress=False)
    generate(recipe, out, workers=1, progress=False, overwrite=True, recipe_text=MINI.read_text())
    assert _checksums(out) == _checksums(root)


def test_the_command_line_generates_a_smaller_copy(tmp_path):
    out = tmp_path / "cli"
    done = subprocess.run([sys.executable, "-m", "ema_env", "generate", str(MINI), "--out", str(out), "--workers", "1",
                           "--episodes", "2"], capture_output=True, text=True, timeout=600,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert done.returncode == 0, done.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert all(manifest["splits"][s]["episodes"] == 2 for s in SPLITS)
    assert store.verify(out) == []


def _card_counts(text: str) -> dict[str, dict[str, int]]:
    from ema_env.data.card import COUNTS_HEADING
    lines = text.split(COUNTS_HEADING, 1)[1].strip().splitlines()
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = {}
    for line in lines[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = {name: int(v) for name, v in zip(header[1:], cells[1:], strict=True)}
    return rows


def test_the_committed_cards_counts_match_the_data(mini):
    """The mini card's table of episodes per split and class is what its generated data hold; v0's is what
    its recipe plans (generation follows the plan, tested above on mini)."""
    from ema_env.data.card import episode_counts, render_card
    from ema_env.faults import FAULT_CLASSES
    recipe, root = mini
    committed = _card_counts((ROOT / "datasets" / "ema-fdi-mini.md").read_text())
    data = episode_counts(root)
    for split in SPLITS:
        assert committed[split] == {**data[split], "all": sum(data[split].values())}
    assert _card_counts(render_card(root)) == committed
    v0 = load_recipe(ROOT / "ema_env" / "data" / "recipes" / "ema-fdi-v0.toml")
    card = (ROOT / "datasets" / "ema-fdi-v0.md").read_text()
    assert v0.hash in card
    for split, row in _card_counts(card).items():
        if split in SPLITS:
            planned = {c: v0.class_counts(split).get(c, 0) for c in FAULT_CLASSES}
            assert row == {**planned, "all": len(v0.plan(split))}
