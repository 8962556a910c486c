"""Generation of a dataset from its recipe: episodes simulated in shards on the environments' own engine,
written as Parquet with checksums, resumable, on local processes or a Dask cluster.

A dataset episode *is* an environment episode. Episode k of a split is drawn by
``recipe.distribution(split, class).sample(recipe.episode_seed(split, k), ...)``
(`ema_env.envs.scenario.EpisodeDistribution.sample`) and run by `ema_env.envs.engine.Engine`, the batch
engine under ``ema_env/FaultDetection-v0``, with its sample period and sensor model, in a batch of the
shard's episodes (and their healthy twins) that logs every sample: the stored measured channels are what
the environment measures, bit for bit, before it normalises them into observations (tested).

A shard is a fixed range of episodes of one split. Its content depends on the recipe and that range
only, so the bytes are identical whatever the number of workers or the scheduler. Workers return the
shard's Parquet files as bytes; this process writes them atomically (`ema_env.data.store.atomic_write`),
then the shard's record, and the manifest last. Re-running on a partial output keeps every shard whose
record and files check out and regenerates the others. A worker that dies costs only the shards in flight
at that moment: the shards already returned are on disk, the local pool is rebuilt and the lost shards are
resubmitted (a dead process breaks a `concurrent.futures` pool, so the other workers' current shards are
redone too); Dask reschedules the lost worker's shard by itself.

Detectability: every faulty episode is also run as its healthy twin (the same episode with the fault
removed: same seed, mission, conditions and sensor noise stream). ``detectable_from_s`` is the first time
from which some noisy sensor channel of the faulty run differs from the twin's by more than
``noise_multiple`` × that sensor's noise standard deviation for ``sustain_samples`` consecutive samples
(NaN: never, or a healthy episode). The noise streams are the same in both runs, so the difference is
the fault's physical effect, quantised.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import math
import multiprocessing
import os
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import pyarrow as pa

import ema_env
from ema_env.envs.engine import Engine
from ema_env.envs.fault_detection import fault_detection_config
from ema_env.envs.layout import RES
from ema_env.envs.scenario import Episode
from ema_env.faults import FAULT_CLASSES, FreeRun
from ema_env.kernel import CHANNELS
from ema_env.sensors import MEASURED_CHANNELS

from . import store
from .recipe import SPLITS, Recipe, parse_recipe

__all__ = ["ShardSpec", "plan_shards", "simulate_shard", "shard_files", "generate", "healthy_twin", "class_counts",
           "DATA_KINDS", "GENERATION_FILE"]

#: The Parquet files of a shard, by directory.
DATA_KINDS = ("episodes", "samples", "true", "twins")
#: Written when a generation starts: which recipe this directory holds (refuses another's).
GENERATION_FILE = "generation.json"
#: How often a shard lost with its worker is resubmitted before the generation gives up.
SHARD_RETRIES = 3


@dataclass(frozen=True)
class ShardSpec:
    """Episodes ``start`` … ``stop - 1`` (indices within ``split``) form shard ``shard`` of the split."""

    split: str
    shard: int
    start: int
    stop: int

    def relative(self, kind: str, suffix: str = ".parquet") -> str:
        return f"{kind}/split={self.split}/part-{self.shard:05d}{suffix}"


def plan_shards(recipe: Recipe) -> list[ShardSpec]:
    """Every shard of the recipe, split by split, ``recipe.shard_episodes`` episodes each (the last may be
    shorter)."""
    specs = []
    for split in SPLITS:
        n = len(recipe.plan(split))
        for shard, start in enumerate(range(0, n, recipe.shard_episodes)):
            specs.append(ShardSpec(split, shard, start, min(start + recipe.shard_episodes, n)))
    return specs


def healthy_twin(episode: Episode) -> Episode:
    """The same episode without its fault: same seed, mission, parameters, conditions and noise stream."""
    return dataclasses.replace(episode, fault=None, fault_class_id=0, severity=0.0, severity_si=0.0,
                               jam_kind="none", jam_envelope=None)


def _progress(t_s: np.ndarray, onset_s: float, ramp_s: float) -> np.ndarray:
    """`ema_env.physics.fault_laws.fault_progress` over an array of times (the same operations)."""
    if ramp_s <= 0.0:
        return np.where(t_s < onset_s, 0.0, 1.0)
    return np.where(t_s < onset_s, 0.0, np.minimum((t_s - onset_s) / ramp_s, 1.0))


def _first_sustained(mask: np.ndarray, length: int) -> int:
    """Index of the first run of at least ``length`` consecutive True in ``mask``, or −1."""
    if length <= 1:
        hits = np.flatnonzero(mask)
        return int(hits[0]) if hits.size else -1
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    long = np.flatnonzero(ends - starts >= length)
    return int(starts[long[0]]) if long.size else -1


def detectable_from_s(faulty: np.ndarray, twin: np.ndarray, noise_std: np.ndarray, t_s: np.ndarray,
                      noise_multiple: float, sustain_samples: int) -> float:
    """First time [s] from which a noisy channel of ``faulty`` (samples × measured channels) leaves ``twin``'s
    by more than ``noise_multiple`` × its noise std for ``sustain_samples`` samples; NaN if never."""
    noisy = noise_std > 0.0
    if not noisy.any():
        return math.nan
    exceed = (np.abs(faulty[:, noisy] - twin[:, noisy]) > noise_multiple * noise_std[noisy]).any(axis=1)
    k = _first_sustained(exceed, sustain_samples)
    return float(t_s[k]) if k >= 0 else math.nan


def _samples_table(ids: np.ndarray, t_s: np.ndarray, measured: np.ndarray, channels: Sequence[str],
                   episodes: Sequence[Episode]) -> pa.Table:
    """Samples of episodes (measured: episodes × samples × MEASURED_CHANNELS) with their labels."""
    n, n_t = len(episodes), t_s.size
    cols = [MEASURED_CHANNELS.index(c) for c in channels]
    class_id = np.zeros((n, n_t), dtype=np.int8)
    active = np.zeros((n, n_t), dtype=bool)
    severity = np.zeros((n, n_t))
    severity_si = np.zeros((n, n_t))
    for i, e in enumerate(episodes):
        if e.fault is None:
            continue
        progress = _progress(t_s, e.onset_s, e.ramp_s)
        active[i] = t_s >= e.onset_s
        class_id[i] = np.where(active[i], e.fault_class_id, 0)
        severity[i] = e.severity * progress
        severity_si[i] = e.severity_si * progress
    data: dict[str, Any] = {
        "episode_id": pa.array(np.repeat(ids, n_t), pa.int64()),
        "sample": pa.array(np.tile(np.arange(n_t, dtype=np.int32), n), pa.int32()),
        "time_s": pa.array(np.tile(t_s, n), pa.float64()),
    }
    for name, col in zip(channels, cols, strict=True):
        data[name] = pa.array(measured[:, :, col].reshape(-1), pa.float64())
    data["class_id"] = pa.array(class_id.reshape(-1), pa.int8())
    data["fault_active"] = pa.array(active.reshape(-1), pa.bool_())
    data["severity"] = pa.array(severity.reshape(-1), pa.float64())
    data["severity_si"] = pa.array(severity_si.reshape(-1), pa.float64())
    return pa.table(data)


def _true_table(ids: np.ndarray, t_s: np.ndarray, true: np.ndarray) -> pa.Table:
    n, n_t = true.shape[:2]
    data: dict[str, Any] = {
        "episode_id": pa.array(np.repeat(ids, n_t), pa.int64()),
        "sample": pa.array(np.tile(np.arange(n_t, dtype=np.int32), n), pa.int32()),
        "time_s": pa.array(np.tile(t_s, n), pa.float64()),
    }
    for c, name in enumerate(CHANNELS):
        data[name] = pa.array(true[:, :, c].reshape(-1), pa.float64())
    return pa.table(data)


def _growth_law(e: Episode) -> str:
    if e.fault is None:
        return "none"
    return "step" if isinstance(e.fault, FreeRun) or e.ramp_s <= 0.0 else "ramp"


def _episodes_table(ids: np.ndarray, indices: Sequence[int], episodes: Sequence[Episode], n_samples: int,
                    detectable: Sequence[float], diverged: np.ndarray) -> pa.Table:
    f8 = lambda values: pa.array(np.asarray(values, dtype=float), pa.float64())  # noqa: E731
    mpt = [e.params.mpt for e in episodes]
    return pa.table({
        "episode_id": pa.array(ids, pa.int64()),
        "episode_seed": pa.array([e.episode_seed for e in episodes], pa.int64()),
        "index": pa.array(indices, pa.int64()),
        "fault_class_id": pa.array([e.fault_class_id for e in episodes], pa.int8()),
        "fault_class_name": pa.array([e.fault_class_name for e in episodes], pa.string()),
        "jam_kind": pa.array([e.jam_kind for e in episodes], pa.string()),
        "fault_onset_s": f8([e.onset_s if e.fault is not None else math.nan for e in episodes]),
        "fault_ramp_s": f8([e.ramp_s for e in episodes]),
        "growth_law": pa.array([_growth_law(e) for e in episodes], pa.string()),
        "severity": f8([e.severity for e in episodes]),
        "severity_si": f8([e.severity_si for e in episodes]),
        "severity_unit": pa.array([e.severity_unit for e in episodes], pa.string()),
        "ambient_temperature_degc": f8([e.ambient_temperature_degc for e in episodes]),
        "initial_temperature_degc": f8([e.initial_temperature_degc for e in episodes]),
        "noise_scale": f8([e.noise_scale for e in episodes]),
        "resolution_scale": f8([e.resolution_scale for e in episodes]),
        "coulomb_friction_n": f8([m.coulomb_friction_n for m in mpt]),
        "stribeck_friction_n": f8([m.stribeck_friction_n for m in mpt]),
        "stiffness_n_per_m": f8([m.stiffness_n_per_m for m in mpt]),
        "rotor_inertia_kg_m2": f8([m.rotor_inertia_kg_m2 for m in mpt]),
        "surface_mass_kg": f8([e.params.load.surface_mass_kg for e in episodes]),
        "mission_kind": pa.array([e.mission.kind for e in episodes], pa.string()),
        "aero_stiffness_n_per_m": f8([e.mission.air_load.stiffness_n_per_m for e in episodes]),
        "n_samples": pa.array([n_samples] * len(episodes), pa.int64()),        # stored samples, t = 0 … T
        "detectable_from_s": f8(detectable),
        "diverged": pa.array(np.asarray(diverged, dtype=bool), pa.bool_()),
    })


def simulate_shard(recipe: Recipe, spec: ShardSpec) -> dict[str, pa.Table]:
    """The tables of one shard (`DATA_KINDS`; ``twins`` only when the recipe stores them)."""
    planned = recipe.plan(spec.split)[spec.start:spec.stop]
    config = fault_detection_config(**recipe.env_kwargs(spec.split), window_length=1, window_stride=1)
    episodes = [recipe.distribution(spec.split, p.class_id).sample(p.episode_seed, recipe.duration_s, config.params)
                for p in planned]
    faulty = [i for i, e in enumerate(episodes) if e.fault is not None]
    runs = episodes + [healthy_twin(episodes[i]) for i in faulty]
    engine = Engine(config, len(runs), log_samples=True)
    engine.start_episodes(range(len(runs)), runs)
    for _ in range(config.n_steps):
        engine.step()
    t_s = np.arange(config.n_samples + 1) * config.sample_period_s
    measured, true = engine.log_measured, engine.log_true
    diverged = engine.res[:, RES.diverged] > 0.5
    detectable = [math.nan] * len(episodes)
    std = config.sensors.std_array()
    for j, i in enumerate(faulty):
        detectable[i] = detectable_from_s(measured[i], measured[len(episodes) + j], std * episodes[i].noise_scale,
                                          t_s, recipe.detectability_noise_multiple,
                                          recipe.detectability_sustain_samples)
    ids = np.array([p.episode_id for p in planned], dtype=np.int64)
    tables = {
        "episodes": _episodes_table(ids, [p.index for p in planned], episodes, t_s.size, detectable,
                                    diverged[:len(episodes)]),
        "samples": _samples_table(ids, t_s, measured[:len(episodes)], recipe.channels, episodes),
        "true": _true_table(ids, t_s, true[:len(episodes)]),
    }
    if recipe.healthy_twins:
        twins = runs[len(episodes):]
        tables["twins"] = _samples_table(ids[faulty], t_s, measured[len(episodes):], recipe.channels, twins)
    return tables


def shard_files(recipe: Recipe | dict, spec: ShardSpec) -> dict[str, tuple[bytes, int]]:
    """What a worker returns: each table of the shard as Parquet bytes, with its row count. ``recipe`` may
    be given as its `Recipe.to_dict` (what is sent to workers)."""
    if not isinstance(recipe, Recipe):
        recipe = parse_recipe(recipe)
    return {kind: (store.parquet_bytes(table, byte_stream_split=kind == "true"), table.num_rows)
            for kind, table in simulate_shard(recipe, spec).items()}


# ---- writing, resuming ----

def _write_shard(root: Path, recipe: Recipe, spec: ShardSpec, files: dict[str, tuple[bytes, int]]) -> None:
    records = [store.atomic_write(root, spec.relative(kind), data, rows)
               for kind, (data, rows) in files.items()]
    first = recipe.plan(spec.split)[spec.start].episode_id
    store.write_shard_record(root, spec.split, spec.shard, [first, first + spec.stop - spec.start], records)


def _shard_done(root: Path, spec: ShardSpec) -> bool:
    """Whether the shard's record and files are there and intact (`_claim` has removed any other recipe's)."""
    record = store.read_shard_record(root, spec.split, spec.shard)
    return record is not None and store.shard_is_valid(root, record)


def _claim(root: Path, recipe: Recipe, overwrite: bool) -> None:
    """Mark ``root`` as this recipe's dataset; refuse another recipe's unless ``overwrite``."""
    marker = root / GENERATION_FILE
    held = None
    for path in (marker, root / "manifest.json"):
        if path.exists():
            try:
                held = json.loads(path.read_text()).get("recipe_hash")
            except (OSError, ValueError):
                held = "unreadable"
            break
    if held is not None and held != recipe.hash:
        if not overwrite:
            raise store.DatasetError(f"{root} holds another dataset (recipe hash {held}, this recipe {recipe.hash}"
                                     f"): choose another --out or pass --overwrite")
        for name in (*DATA_KINDS, "shards"):
            shutil.rmtree(root / name, ignore_errors=True)
        for name in ("manifest.json", GENERATION_FILE):
            (root / name).unlink(missing_ok=True)
    (root / "manifest.json").unlink(missing_ok=True)        # rewritten last, once every shard is there
    claim = {"name": recipe.name, "recipe_hash": recipe.hash}
    store.atomic_write(root, GENERATION_FILE, json.dumps(claim, sort_keys=True).encode(), 1)


def _manifest(root: Path, recipe: Recipe, specs: Sequence[ShardSpec], generation_time_s: float,
              extra_files: Sequence[store.FileRecord] = ()) -> dict:
    files = [record.to_dict() for record in extra_files]
    for spec in specs:
        record = store.read_shard_record(root, spec.split, spec.shard)
        files.extend(record["files"])
    versions = {}
    for module in ("numpy", "numba", "llvmlite", "scipy", "gymnasium", "pyarrow"):
        try:
            versions[module] = sys.modules[module].__version__ if module in sys.modules else \
                __import__(module).__version__
        except (ImportError, AttributeError):
            versions[module] = None
    return {
        "format": "ema-env-dataset", "format_version": 1, "name": recipe.name, "recipe_hash": recipe.hash,
        "recipe": recipe.to_dict(), "ema_env_version": ema_env.__version__, "versions": versions,
        "python": sys.version.split()[0], "generation_time_s": generation_time_s,
        "splits": {split: {"episodes": len(recipe.plan(split)),
                           "shards": sum(1 for s in specs if s.split == split),
                           "class_counts": class_counts(root, split)} for split in SPLITS},
        "files": sorted(files, key=lambda f: f["path"]),
    }


def class_counts(root: str | os.PathLike, split: str) -> dict[str, int]:
    """Episodes of ``split`` per class name (every class of `FAULT_CLASSES`, in its order), read from the
    episodes tables written in ``root``."""
    import pyarrow.parquet as pq
    names: list[str] = []
    for path in sorted((Path(root) / "episodes" / f"split={split}").glob("part-*.parquet")):
        names += pq.read_table(path, columns=["fault_class_name"]).column(0).to_pylist()
    return {c: names.count(c) for c in FAULT_CLASSES}


# ---- execution ----

def _run_local(recipe: Recipe, todo: list[ShardSpec], workers: int,
               done: Callable[[ShardSpec, dict[str, tuple[bytes, int]]], None],
               work: Callable[[Any, ShardSpec], dict[str, tuple[bytes, int]]] = shard_files) -> None:
    """Run ``work`` (a module-level function, `shard_files`) on every shard of ``todo`` in ``workers``
    processes; a shard whose process dies is resubmitted to a new pool, `SHARD_RETRIES` times at most."""
    if workers <= 1:
        for spec in todo:
            done(spec, work(recipe, spec))
        return
    sent = recipe.to_dict()
    tries = dict.fromkeys(todo, 0)
    pending = list(todo)
    context = multiprocessing.get_context("spawn")
    while pending:
        with concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {pool.submit(work, sent, spec): spec for spec in pending}
            pending = []
            for future in concurrent.futures.as_completed(futures):
                spec = futures.pop(future)              # its bytes are freed once written
                try:
                    files = future.result()
                except concurrent.futures.process.BrokenProcessPool:
                    tries[spec] += 1                      # its worker died (or another's took the pool down)
                    if tries[spec] > SHARD_RETRIES:
                        raise RuntimeError(f"shard {spec.relative('samples')} lost its worker {tries[spec]} times"
                                           ) from None
                    pending.append(spec)
                    continue
                done(spec, files)


def _run_dask(recipe: Recipe, todo: list[ShardSpec], scheduler: str,
              done: Callable[[ShardSpec, dict[str, tuple[bytes, int]]], None]) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError as e:
        raise ImportError("--scheduler needs dask.distributed: pip install 'ema-env[dask]'") from e
    sent = recipe.to_dict()
    with Client(scheduler) as client:
        futures = {client.submit(shard_files, sent, spec, pure=False, retries=SHARD_RETRIES): spec
                   for spec in todo}
        for future in as_completed(futures):
            done(futures.pop(future), future.result())


def generate(recipe: Recipe, out_dir: str | os.PathLike, *, workers: int | None = None,
             scheduler: str | None = None, overwrite: bool = False, progress: bool = True,
             recipe_text: str | None = None) -> dict:
    """Generate (or complete) the dataset of ``recipe`` in ``out_dir``; return its manifest.

    ``workers``: local processes (default: the number of cores; 1 runs in this process); ``scheduler``:
    the address of a running ``dask.distributed`` scheduler instead. Shards already written and valid
    are kept. ``overwrite`` lets it replace another recipe's dataset. ``recipe_text``: the recipe's
    source, stored as ``recipe.toml``.
    """
    import time

    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    root = Path(out_dir)
    root.mkdir(parents=True, exist_ok=True)
    _claim(root, recipe, overwrite)
    extra = []
    if recipe_text is not None:
        extra.append(store.atomic_write(root, "recipe.toml", recipe_text.encode(), recipe_text.count("\n")))
    specs = plan_shards(recipe)
    todo = [spec for spec in specs if not _shard_done(root, spec)]
    total = sum(s.stop - s.start for s in specs)
    bar = _progress_bar(total, total - sum(s.stop - s.start for s in todo), progress)
    start = time.perf_counter()

    def done(spec: ShardSpec, files: dict[str, tuple[bytes, int]]) -> None:
        _write_shard(root, recipe, spec, files)
        bar.update(spec.stop - spec.start)

    try:
        if scheduler is not None:
            _run_dask(recipe, todo, scheduler, done)
        else:
            _run_local(recipe, todo, workers or os.cpu_count() or 1, done)
    finally:
        bar.close()
    manifest = _manifest(root, recipe, specs, time.perf_counter() - start, extra)
    store.write_manifest(root, manifest)
    return manifest


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress_bar(total: int, initial: int, enabled: bool) -> Any:
    if not enabled:
        return _NoBar()
    try:
        from tqdm import tqdm
    except ImportError:
        return _NoBar()
    return tqdm(total=total, initial=initial, unit="episode", desc="ema-env generate", smoothing=0.1)
