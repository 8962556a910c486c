"""Dataset storage and loading (`ema_env.data.store`, `ema_env.data.dataset`, ``ema-env verify``) on a small
synthetic dataset written with the store's own functions: checksums, manifest, verification, refusal of
corrupt files, atomic writes, episodes, causal windows and the PyTorch view."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
pads = pytest.importorskip("pyarrow.dataset")
pq = pytest.importorskip("pyarrow.parquet")

import ema_env  # noqa: E402
from ema_env.data import store  # noqa: E402
from ema_env.data.dataset import FaultDataset, load  # noqa: E402
from ema_env.data.store import DatasetError  # noqa: E402
from ema_env.sensors import MEASURED_CHANNELS  # noqa: E402

SAMPLE_PERIOD_S = 0.002
CHANNELS = MEASURED_CHANNELS[:3]
#: (split, shard) -> [(episode_id, n_samples, class_id, onset sample or None)]
SHARDS = {
    ("train", 0): [(0, 240, 0, None), (1, 300, 1, 100)],
    ("train", 1): [(2, 180, 2, 30), (3, 260, 3, 0)],
    ("val", 0): [(10, 220, 1, 50)],
    ("val", 1): [(11, 200, 0, None), (12, 199, 2, 120)],
}
CLASS_NAMES = {0: "healthy", 1: "jam", 2: "wear", 3: "cooling_loss"}


def _value(episode_id: np.ndarray, sample: np.ndarray, channel: int) -> np.ndarray:
    """Made-up channel value that encodes where it comes from: episode id, sample index and channel."""
    return episode_id * 10_000.0 + sample + 0.125 * channel


def _tables(split: str, episodes: list[tuple[int, int, int, int | None]]) -> dict[str, pa.Table]:
    ep_rows, samples, true = [], [], []
    for index, (episode_id, n, cls, onset) in enumerate(episodes):
        sample = np.arange(n, dtype=np.int32)
        eid = np.full(n, episode_id, dtype=np.int64)
        time_s = sample * SAMPLE_PERIOD_S
        active = np.zeros(n, bool) if onset is None else sample >= onset
        severity = np.where(active, 0.5, 0.0)
        cols = {"episode_id": eid, "sample": sample, "time_s": time_s}
        cols.update({name: _value(eid, sample, j) for j, name in enumerate(CHANNELS)})
        cols.update({"class_id": np.where(active, cls, 0).astype(np.int8), "fault_active": active,
                     "severity": severity, "severity_si": severity * 1e3})
        samples.append(pa.table(cols))
        tcols = {"episode_id": eid, "sample": sample, "time_s": time_s}
        tcols.update({name: _value(eid, sample, j) + 0.5 for j, name in enumerate(ema_env.CHANNELS)})
        true.append(pa.table(tcols))
        healthy = onset is None
        ep_rows.append({
            "episode_id": episode_id, "episode_seed": 1000 + episode_id, "index": index,
            "fault_class_id": cls, "fault_class_name": CLASS_NAMES[cls], "jam_kind": "none",
            "fault_onset_s": float("nan") if healthy else onset * SAMPLE_PERIOD_S, "fault_ramp_s": 0.0,
            "growth_law": "none" if healthy else "step", "severity": 0.0 if healthy else 0.5,
            "severity_si": 0.0 if healthy else 500.0, "severity_unit": "N", "ambient_temperature_degc": 15.0,
            "initial_temperature_degc": 20.0, "noise_scale": 1.0, "resolution_scale": 1.0,
            "coulomb_friction_n": 300.0, "stribeck_friction_n": 150.0, "stiffness_n_per_m": 1e8,
            "rotor_inertia_kg_m2": 2e-3, "surface_mass_kg": 50.0, "mission_kind": "steps",
            "aero_stiffness_n_per_m": 1e5, "n_samples": n,
            "detectable_from_s": float("nan") if healthy else (onset + 5) * SAMPLE_PERIOD_S, "diverged": False,
        })
    ep_table = pa.Table.from_pylist(ep_rows)
    i = ep_table.schema.get_field_index("fault_class_id")
    ep_table = ep_table.set_column(i, "fault_class_id", ep_table.column(i).cast(pa.int8()))
    return {"episodes": ep_table, "samples": pa.concat_tables(samples), "true": pa.concat_tables(true)}


def _write_dataset(root: Path) -> dict:
    files = []
    for (split, shard), episodes in SHARDS.items():
        records = [store.atomic_write(root, store.part_path(kind, split, shard), store.parquet_bytes(table),
                                      table.num_rows)
                   for kind, table in _tables(split, episodes).items()]
        store.write_shard_record(root, split, shard, (episodes[0][0], episodes[-1][0] + 1), records)
        files.extend(records)
    (root / "recipe.toml").write_text('name = "tiny"\n')
    manifest = {"format": store.FORMAT, "format_version": store.FORMAT_VERSION, "name": "tiny",
                "recipe_hash": "0" * 16, "recipe": {"name": "tiny", "sample_period_s": SAMPLE_PERIOD_S},
                "splits": {"train": {"episodes": 4, "shards": 2}, "val": {"episodes": 3, "shards": 2}},
                "files": sorted(files, key=lambda f: f.path)}
    store.write_manifest(root, manifest)
    return manifest


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("pristine")
    _write_dataset(root)
    return root


@pytest.fixture
def dataset_dir(pristine: Path, tmp_path: Path) -> Path:
    """A fresh copy of the synthetic dataset, free to corrupt."""
    return Path(shutil.copytree(pristine, tmp_path / "ds"))


def _cli_verify(root: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ema_env", "verify", str(root)], capture_output=True, text=True,
                          timeout=120)


# --- store ----------------------------------------------------------------------------------------

def test_parquet_bytes_deterministic_and_round_trip() -> None:
    table = _tables("train", SHARDS[("train", 0)])["samples"]
    data = store.parquet_bytes(table)
    assert data == store.parquet_bytes(table)
    assert store.table_from_parquet_bytes(data).equals(table)
    meta = pq.read_metadata(pa.BufferReader(data))
    assert meta.num_rows == table.num_rows
    assert meta.row_group(0).column(0).compression == "ZSTD"
    assert meta.row_group(0).column(0).statistics is not None


def test_file_record_round_trip() -> None:
    rec = store.FileRecord("samples/split=train/part-00000.parquet", "a" * 64, 10, 1234)
    assert store.FileRecord.from_dict(json.loads(json.dumps(rec.to_dict()))) == rec
    with pytest.raises(DatasetError):
        store.FileRecord.from_dict({"path": "../x", "sha256": "a" * 64, "rows": 1, "bytes": 1})


def test_pristine_dataset_verifies(pristine: Path) -> None:
    assert store.verify(pristine) == []
    manifest = store.read_manifest(pristine)
    assert len(manifest["files"]) == 3 * len(SHARDS)
    assert json.loads((pristine / "manifest.json").read_text()) == manifest


def test_shard_records(dataset_dir: Path) -> None:
    record = store.read_shard_record(dataset_dir, "train", 1)
    assert record["split"] == "train" and record["shard"] == 1 and record["episodes"] == [2, 4]
    assert {f["path"] for f in record["files"]} == {f"{k}/split=train/part-00001.parquet"
                                                     for k in ("episodes", "samples", "true")}
    assert store.shard_is_valid(dataset_dir, record)
    assert store.read_shard_record(dataset_dir, "test", 0) is None
    (dataset_dir / "true/split=train/part-00001.parquet").unlink()
    assert not store.shard_is_valid(dataset_dir, record)
    (dataset_dir / "shards/split=train/part-00000.json").write_text("{")
    with pytest.raises(DatasetError, match="shards/split=train/part-00000.json"):
        store.read_shard_record(dataset_dir, "train", 0)


def test_atomic_write_leaves_no_temporary_file(tmp_path: Path) -> None:
    rec = store.atomic_write(tmp_path, "a/b.bin", b"new bytes", rows=0)
    assert (tmp_path / "a/b.bin").read_bytes() == b"new bytes"
    assert rec.bytes == 9 and rec.sha256 == store.sha256_file(tmp_path / "a/b.bin")
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["b.bin"]


def test_atomic_write_crash_keeps_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    store.atomic_write(tmp_path, "a/b.bin", b"old content", rows=0)

    def crash(src: str, dst: str) -> None:
        raise OSError("simulated crash before the rename")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError, match="simulated crash"):
        store.atomic_write(tmp_path, "a/b.bin", b"new content, longer", rows=0)
    with pytest.raises(OSError, match="simulated crash"):
        store.atomic_write(tmp_path, "a/c.bin", b"never there", rows=0)
    assert (tmp_path / "a/b.bin").read_bytes() == b"old content"
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["b.bin"]


def test_read_manifest_refusals(tmp_path: Path, pristine: Path) -> None:
    with pytest.raises(DatasetError, match="manifest.json: missing"):
        store.read_manifest(tmp_path)
    good = json.loads((pristine / "manifest.json").read_text())
    for key, value, message in [("format", "other", "format"), ("format_version", 2, "format_version"),
                                ("recipe_hash", None, "missing key.*recipe_hash")]:
        bad = dict(good)
        if value is None:
            del bad[key]
        else:
            bad[key] = value
        (tmp_path / "manifest.json").write_text(json.dumps(bad))
        with pytest.raises(DatasetError, match=f"manifest.json: .*{message}"):
            store.read_manifest(tmp_path)
    with pytest.raises(DatasetError, match="manifest.json"):
        store.write_manifest(tmp_path, {"format": store.FORMAT})


# --- loading --------------------------------------------------------------------------------------

def test_load_and_episode(pristine: Path) -> None:
    ds = load(pristine, "train")
    assert isinstance(ds, FaultDataset) and ds.split == "train" and ds.root == pristine
    assert len(ds) == 4 and ds.episode_ids.tolist() == [0, 1, 2, 3] and ds.episode_ids.dtype == np.int64
    assert ds.channels == CHANNELS
    assert ds.sample_period_s == SAMPLE_PERIOD_S
    assert ds.manifest["name"] == "tiny"
    assert ds.episodes.column("episode_id").to_pylist() == [0, 1, 2, 3]
    assert "split" not in ds.episodes.column_names

    ep = ds.episode(1, true=True)
    n = 300
    assert ep["X"].shape == (n, len(CHANNELS)) and ep["X"].dtype == np.float64
    np.testing.assert_array_equal(ep["time_s"], np.arange(n) * SAMPLE_PERIOD_S)
    for j in range(len(CHANNELS)):
        np.testing.assert_array_equal(ep["X"][:, j], _value(1, np.arange(n), j))
    assert ep["class_id"].dtype == np.int64
    np.testing.assert_array_equal(ep["class_id"], np.where(np.arange(n) >= 100, 1, 0))
    np.testing.assert_array_equal(ep["fault_active"], np.arange(n) >= 100)
    assert ep["severity"].shape == (n,)
    assert set(ep["true"]) == set(ema_env.CHANNELS)
    np.testing.assert_array_equal(ep["true"]["x_surface_m"], _value(1, np.arange(n), 1) + 0.5)

    sub = ds.episode(2, channels=[CHANNELS[2], CHANNELS[0]])
    np.testing.assert_array_equal(sub["X"][:, 0], _value(2, np.arange(180), 2))
    np.testing.assert_array_equal(sub["X"][:, 1], _value(2, np.arange(180), 0))
    with pytest.raises(KeyError):
        ds.episode(10)
    with pytest.raises(ValueError, match="not stored"):
        ds.episode(0, channels=["torque_motor_nm"])


def test_load_refuses_unknown_split_and_split_without_files(pristine: Path) -> None:
    with pytest.raises(ValueError, match="train, val, test, test_shift"):
        load(pristine, "validation")
    with pytest.raises(DatasetError, match="split 'test' has no"):
        load(pristine, "test")


@pytest.mark.parametrize("length, stride", [(50, 1), (64, 7), (200, 50)])
def test_windows(pristine: Path, length: int, stride: int) -> None:
    ds = load(pristine, "train")
    X, y = ds.windows(length, stride)
    ends = []
    for episode_id, n, cls, onset in SHARDS[("train", 0)] + SHARDS[("train", 1)]:
        for end in range(length - 1, n, stride):
            ends.append((episode_id, end, 0 if onset is None or end < onset else cls))
    assert X.shape == (len(ends), length, len(CHANNELS)) and X.dtype == np.float32
    assert y.shape == (len(ends),) and y.dtype == np.int64
    assert y.tolist() == [c for _, _, c in ends]
    first = X[:, :, 0].astype(np.float64)
    episode_of = np.floor(first / 10_000.0)
    sample_of = first - episode_of * 10_000.0
    assert np.all(episode_of == episode_of[:, :1]), "a window crosses two episodes"
    assert episode_of[:, 0].tolist() == [e for e, _, _ in ends]
    np.testing.assert_array_equal(sample_of[:, -1], [end for _, end, _ in ends])
    np.testing.assert_array_equal(np.diff(sample_of, axis=1), 1.0)
    X1, _ = ds.windows(length, stride, channels=[CHANNELS[1]])
    np.testing.assert_allclose(X1[:, :, 0], X[:, :, 1])


def test_windows_longer_than_every_episode(pristine: Path) -> None:
    X, y = load(pristine, "val").windows(1000, 1)
    assert X.shape == (0, 1000, len(CHANNELS)) and y.shape == (0,)


def test_torch_views(pristine: Path) -> None:
    torch = pytest.importorskip("torch")
    ds = load(pristine, "val")
    episodes = ds.torch()
    assert isinstance(episodes, torch.utils.data.Dataset) and len(episodes) == 3
    X, y = episodes[2]
    assert X.dtype == torch.float32 and X.shape == (199, len(CHANNELS))
    assert y.dtype == torch.int64 and y.shape == (199,)
    ref = ds.episode(12)
    np.testing.assert_array_equal(y.numpy(), ref["class_id"])
    np.testing.assert_allclose(X.numpy(), ref["X"].astype(np.float32))

    windows = ds.torch(window_length=40, stride=9)
    Xw, yw = ds.windows(40, 9)
    assert len(windows) == Xw.shape[0]
    for i in (0, len(windows) // 2, len(windows) - 1):
        xi, yi = windows[i]
        assert xi.shape == (40, len(CHANNELS)) and yi.dtype == torch.int64 and yi.ndim == 0
        np.testing.assert_array_equal(xi.numpy(), Xw[i])
        assert int(yi) == yw[i]
    batch_X, batch_y = next(iter(torch.utils.data.DataLoader(windows, batch_size=8)))
    assert batch_X.shape == (8, 40, len(CHANNELS)) and batch_y.shape == (8,)


def test_layout_reads_as_hive_partitioned(pristine: Path) -> None:
    table = pads.dataset(pristine / "samples", format="parquet", partitioning="hive").to_table()
    assert "split" in table.column_names
    counts = {split: sum(n for (s, _), eps in SHARDS.items() if s == split for _, n, _, _ in eps)
              for split in ("train", "val")}
    splits = table.column("split").to_pylist()
    assert {s: splits.count(s) for s in set(splits)} == counts


def test_load_without_verification_warns(pristine: Path) -> None:
    with pytest.warns(UserWarning, match="checksums were not checked"):
        ds = load(pristine, "train", verify=False)
    assert len(ds) == 4


# --- corruption -----------------------------------------------------------------------------------

SAMPLES_PART = "samples/split=train/part-00001.parquet"


def _flip_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


@pytest.mark.parametrize("bad_file, damage", [
    (SAMPLES_PART, _flip_byte),
    (SAMPLES_PART, lambda p: p.unlink()),
    ("manifest.json", _truncate),
], ids=["flipped-byte", "missing-shard", "truncated-manifest"])
def test_corruption_is_refused_and_reported(dataset_dir: Path, bad_file: str, damage) -> None:
    damage(dataset_dir / bad_file)
    with pytest.raises(DatasetError, match=bad_file):
        load(dataset_dir, "train")
    problems = store.verify(dataset_dir)
    assert problems and all(p.startswith(bad_file) for p in problems)
    result = _cli_verify(dataset_dir)
    assert result.returncode != 0
    assert bad_file in result.stderr


def test_verify_reports_every_bad_file_and_strays(dataset_dir: Path) -> None:
    _flip_byte(dataset_dir / SAMPLES_PART)
    (dataset_dir / "true/split=val/part-00000.parquet").unlink()
    (dataset_dir / "samples/split=val/.part-00002.parquet.abc.tmp").write_bytes(b"partial")
    (dataset_dir / "twins/split=val").mkdir(parents=True)
    (dataset_dir / "twins/split=val/part-00000.parquet").write_bytes(b"unlisted")
    problems = store.verify(dataset_dir)
    bad = {p.split(": ")[0] for p in problems}
    assert bad == {SAMPLES_PART, "true/split=val/part-00000.parquet", "samples/split=val/.part-00002.parquet.abc.tmp",
                   "twins/split=val/part-00000.parquet"}
    with pytest.raises(DatasetError) as info:
        load(dataset_dir, "val")
    assert all(path in str(info.value) for path in bad)
    result = _cli_verify(dataset_dir)
    assert result.returncode == 1 and all(path in result.stderr for path in bad)


def test_cli_verify_ok(pristine: Path) -> None:
    result = _cli_verify(pristine)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 1 and "OK" in lines[0]


def test_import_ema_env_does_not_import_pyarrow() -> None:
    code = "import sys, ema_env, ema_env.data; assert 'pyarrow' not in sys.modules, 'pyarrow imported'"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr


def test_samples_of_an_episode_outside_the_split_are_refused(dataset_dir: Path) -> None:
    part = dataset_dir / SAMPLES_PART
    extra = _tables("train", [(99, 50, 1, 10)])["samples"]
    table = pa.concat_tables([store.table_from_parquet_bytes(part.read_bytes()), extra])
    part.write_bytes(store.parquet_bytes(table))
    assert store.verify(dataset_dir)[0].startswith(SAMPLES_PART)
    with pytest.warns(UserWarning, match="checksums were not checked"):
        ds = load(dataset_dir, "train", verify=False)
    with pytest.raises(DatasetError, match=f"{SAMPLES_PART}: samples of episode.*99"):
        ds.windows(10, 1)
