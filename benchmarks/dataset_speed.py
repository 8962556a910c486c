"""Speed of dataset generation, writing included, at 1 and 2 local workers, against `simulate_batch` at
the same output rate in the same run; bytes on disk per simulated second and peak memory.

Generation is ``ema_env.data.generate.generate(recipe, out_dir, workers=w, progress=False)`` on the recipe
``ema_env/data/recipes/ema-fdi-v0.toml`` shrunk with ``recipe.with_episodes(k)`` (at most k episodes per split), into
a fresh temporary directory per run, at two sizes (k and 2k episodes per split) and 1 and 2 workers.
Every faulty episode is also simulated as its healthy twin (same duration) for the detectability labels,
so the simulated time of a run is the episodes' duration plus the faulty episodes' duration again;
the twins are counted. The reference is ``ema_env.simulate_batch(level="full", ...)`` at the recipe's
output rate (1 kHz) on a batch of ``recipe.shard_episodes`` scenarios of the recipe's duration, with the
drawn step commands, load steps, wear and cooling-loss faults of ``benchmarks/kernel_speed.py``.

Every run is made in a fresh process (this script, run again with a hidden option), as one ``ema-env
generate`` would be, so that its memory figures start from the same state: there, after an untimed
warm-up (numba compilation, or the load of the compiled code from the cache: the reference's kernel and
a generation of one episode per split at the same worker count), the reference is timed, then the
generation. Each figure is the best (shortest wall time) of a few repetitions, made in rounds: in each
round every case once (both sizes in alternating order from round to round), so that a change in the
machine's load hits every case alike. The ratio uses the best reference of the whole run (that of the
case's own processes is recorded too). For each run the script records:

- the wall time (`time.perf_counter`) and the CPU time of the measuring process and its children (user
  + system, `resource.getrusage` ``RUSAGE_SELF`` + ``RUSAGE_CHILDREN``: the workers are joined, so
  counted, when `generate` returns);
- the bytes on disk: the sum of the manifest's file sizes, split by kind (episodes, samples, true,
  twins), per stored simulated second (the episodes' duration; the twins are not stored by this
  recipe), and every file of the directory (shard records and manifest included);
- memory, from ``/proc`` (Linux): the measuring (generating) process's peak resident set (its
  ``VmHWM``, reset before the run through ``/proc/self/clear_refs``), the largest peak of a worker, and
  the largest sum of the resident sets of the process and its workers, sampled every
  `MEMORY_SAMPLE_S`. ``ru_maxrss`` of
  ``RUSAGE_SELF`` (since that reset, which clears it too) and ``RUSAGE_CHILDREN`` (every worker reaped
  so far) is recorded at the end of the run as well; Linux starts a spawned worker's count from the
  memory of the process it was forked from, so the children's figure is at least this process's size
  when it started its workers, whatever the workers used.

Rates: simulated seconds per wall second (twins included), the same per core (divided by min(workers,
cores), cores being the CPUs this process may run on), and episodes per second. Targets: generation per
core ≥ `TARGET_RATIO_PER_CORE` × the reference's simulated seconds per wall second (at 1 and at 2
workers, at the larger size); cost linear in the number of episodes (wall time per episode at 2k over
that at k ≤ `TARGET_LINEARITY`); peak resident set ≤ `TARGET_PEAK_RSS_BYTES` whatever the size: that of
the largest process and that of all of them together, measured, and for the full recipe a bound: the
generating process's peak extrapolated from its growth between k and 2k, plus the workers' peaks.

One shard (``recipe.shard_episodes`` episodes of the train split, 1 worker) is also profiled with
cProfile (a few runs under one profile) and its time split into the plant's RK4 steps, the sensor pass,
engine set-up, table building, Parquet encoding, checksums, file writes and the rest (`PROFILE_PARTS`);
the top entries by cumulative time are written next to the JSON (``dataset_speed_profile.txt``).

Writes ``benchmarks/results/dataset_speed.json`` and prints Markdown tables (`render_table`). Run from
the repository root:

    python benchmarks/dataset_speed.py            # about 1.5 minutes once compiled
    python benchmarks/dataset_speed.py --quick    # smoke test (1 and 2 episodes per split), 10-15 s
    python benchmarks/dataset_speed.py --table benchmarks/results/dataset_speed.json   # the tables again
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import datetime
import io
import json
import os
import pstats
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import _machine  # (first: one thread for every numerical library, inherited by the workers)
import numba  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import ema_env  # noqa: E402
from ema_env import numba_cache  # noqa: E402
from ema_env.data.generate import DATA_KINDS, generate, plan_shards  # noqa: E402
from ema_env.data.recipe import SPLITS, Recipe, load_recipe  # noqa: E402
from ema_env.faults import FAULT_CLASSES  # noqa: E402

DEFAULT_OUT = ROOT / "benchmarks" / "results" / "dataset_speed.json"
RECIPE_PATH = ROOT / "ema_env" / "data" / "recipes" / "ema-fdi-v0.toml"

#: Targets: generation per core over `simulate_batch` (simulated seconds per wall second); wall time per
#: episode at 2k episodes per split over that at k; peak resident set [bytes].
TARGET_RATIO_PER_CORE = 0.6
TARGET_LINEARITY = 1.1
TARGET_PEAK_RSS_BYTES = 2.0e9
#: Interval of the memory sampler [s].
MEMORY_SAMPLE_S = 0.05
#: Longest a measuring process may run [s].
CHILD_TIMEOUT_S = 1800.0
#: How often a run is made again when the package's sources changed while it ran.
SOURCE_CHANGE_RETRIES = 2
#: Entries of the profile report, by cumulative time.
PROFILE_TOP = 30
#: ``ru_maxrss`` unit: kilobytes on Linux, bytes on macOS.
_MAXRSS_BYTES = 1 if sys.platform == "darwin" else 1024


@dataclass(frozen=True)
class Config:
    """Sizes of one run."""

    sizes: tuple[int, int]
    """Episodes per split: k and 2k (`Recipe.with_episodes`)."""
    workers: tuple[int, ...]
    repeats: int
    profile_episodes: int | None
    """Episodes of the profiled shard (None: ``recipe.shard_episodes``)."""
    quick: bool

    @classmethod
    def full(cls) -> Config:
        return cls(sizes=(50, 100), workers=(1, 2), repeats=3, profile_episodes=None, quick=False)

    @classmethod
    def smoke(cls) -> Config:
        return cls(sizes=(1, 2), workers=(1, 2), repeats=1, profile_episodes=2, quick=True)


def cores() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


# ---------------------------------------------------------------------------------------------------------
# measuring helpers


def _cpu_and_maxrss() -> tuple[float, int, int]:
    """CPU time [s] of this process and its waited-for children, and ``ru_maxrss`` of both [bytes]."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return (me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime, me.ru_maxrss * _MAXRSS_BYTES,
            kids.ru_maxrss * _MAXRSS_BYTES)


def _status_kb(pid: int | str, field: str) -> int | None:
    """A ``kB`` field of ``/proc/<pid>/status`` (``VmRSS``, ``VmHWM``), or None."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    match = re.search(rf"^{field}:\s+(\d+)\s+kB", text, re.M)
    return int(match.group(1)) if match else None


def _descendants(pid: int) -> list[int]:
    """The live descendants of ``pid`` (``/proc/<pid>/task/<tid>/children``)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            tasks = os.listdir(f"/proc/{p}/task")
        except OSError:
            continue
        for tid in tasks:
            try:
                kids = [int(c) for c in Path(f"/proc/{p}/task/{tid}/children").read_text().split()]
            except OSError:
                continue
            out.extend(kids)
            todo.extend(kids)
    return out


class TreeMemory:
    """Peak memory of this process and its descendants over a ``with`` block, from ``/proc`` (Linux).

    On entry this process's ``VmHWM`` is reset (``/proc/self/clear_refs``, value 5) and a thread starts
    sampling, every `MEMORY_SAMPLE_S`, the ``VmRSS`` and ``VmHWM`` of this process and of each descendant.
    `result` gives this process's peak (``VmHWM`` at the end; since the reset when it worked), the largest
    ``VmHWM`` seen of a descendant (the workers, and multiprocessing's resource tracker), and the largest
    sampled sum of the resident sets; None where ``/proc`` is not readable.
    """

    def __init__(self, interval_s: float = MEMORY_SAMPLE_S) -> None:
        self.interval_s = interval_s
        self.reset = False
        self.peaks: dict[int, int] = {}
        self.total_kb = 0
        self.samples = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _sample(self) -> None:
        me = os.getpid()
        total = 0
        for pid in (me, *_descendants(me)):
            rss, hwm = _status_kb(pid, "VmRSS"), _status_kb(pid, "VmHWM")
            if rss is None:
                continue
            total += rss
            if pid != me and hwm is not None:
                self.peaks[pid] = max(self.peaks.get(pid, 0), hwm)
        self.total_kb = max(self.total_kb, total)
        self.samples += 1

    def _run(self) -> None:
        while not self._stop.wait(self.interval_s):
            self._sample()

    def __enter__(self) -> TreeMemory:
        try:
            Path("/proc/self/clear_refs").write_text("5")
            self.reset = True
        except OSError:
            self.reset = False
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        self._sample()

    def result(self) -> dict[str, Any]:
        own = _status_kb("self", "VmHWM")
        kb = lambda v: None if v is None else int(v) * 1024  # noqa: E731
        return {"self_peak_bytes": kb(own), "self_peak_since_reset": self.reset,
                "worker_peak_bytes": kb(max(self.peaks.values())) if self.peaks else None,
                "descendants_seen": len(self.peaks),
                "total_peak_sampled_bytes": kb(max(self.total_kb, own or 0)) if own is not None else None,
                "samples": self.samples}


def timed(run: Callable[[], Any]) -> tuple[Any, dict[str, float]]:
    """``run()``'s value, with its wall time and the CPU time of this process and its children [s]."""
    cpu0 = _cpu_and_maxrss()[0]
    t0 = time.perf_counter()
    value = run()
    wall = time.perf_counter() - t0
    cpu = _cpu_and_maxrss()[0] - cpu0
    return value, {"wall_s": wall, "cpu_s": cpu}


# ---------------------------------------------------------------------------------------------------------
# generation


def _shard_layout(recipe: Recipe) -> dict[str, Any]:
    shards = plan_shards(recipe)
    return {"shards": len(shards), "shard_episodes": sorted({s.stop - s.start for s in shards})}


def run_generation(recipe: Recipe, workers: int, work_dir: Path | None) -> dict[str, Any]:
    """One timed generation of ``recipe`` into a fresh temporary directory (removed afterwards)."""
    tmp = Path(tempfile.mkdtemp(prefix="dataset_speed-", dir=work_dir))
    try:
        out = tmp / "dataset"
        with TreeMemory() as memory:
            manifest, timing = timed(lambda: generate(recipe, out, workers=workers, progress=False))
        _, ru_self, ru_children = _cpu_and_maxrss()
        by_kind = dict.fromkeys((*DATA_KINDS, "other"), 0)
        for f in manifest["files"]:
            kind = f["path"].split("/", 1)[0]
            by_kind[kind if kind in by_kind else "other"] += int(f["bytes"])
        directory_bytes = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    episodes = sum(s["episodes"] for s in manifest["splits"].values())
    healthy = sum(s["class_counts"].get(FAULT_CLASSES[0], 0) for s in manifest["splits"].values())
    duration = recipe.duration_s
    faulty = episodes - healthy
    return {**timing, "episodes": episodes, "faulty_episodes": faulty, "episode_s": episodes * duration,
            "twin_s": faulty * duration, "simulated_s": (episodes + faulty) * duration,
            "manifest_bytes": sum(by_kind.values()), "manifest_bytes_by_kind": by_kind,
            "directory_bytes": directory_bytes,
            "memory": {**memory.result(), "ru_maxrss_self_bytes": ru_self, "ru_maxrss_children_bytes": ru_children},
            "generation_time_s_in_manifest": manifest["generation_time_s"]}


# ---------------------------------------------------------------------------------------------------------
# reference: simulate_batch


def reference_inputs(n: int, duration_s: float, rate_hz: float) -> dict[str, Any]:
    """The arguments of `simulate_batch` for ``n`` scenarios of ``benchmarks/kernel_speed.py``'s batch
    (`kernel_speed.varied_scenarios`), held on the output grid."""
    import kernel_speed  # here, not at the top: the workers import this script, and need none of it

    scens = kernel_speed.varied_scenarios(n, duration_s)
    t_s = np.arange(round(duration_s * rate_hz) + 1) / rate_hz
    return {"level": "full", "duration_s": duration_s,
            "position_command_m": np.stack([s.mission.command(t_s) for s in scens]),
            "external_force_n": np.stack([s.mission.load(t_s) for s in scens]),
            "faults": [list(s.faults) for s in scens], "params": [s.params for s in scens],
            "ambient_temperature_degc": [s.ambient_temperature_degc for s in scens],
            "output_rate_hz": rate_hz, "on_blowup": "flag", "variation": kernel_speed.BATCH_VARIATION}


def _reference_call(inputs: dict[str, Any]) -> ema_env.BatchTrajectory:
    kwargs = {k: v for k, v in inputs.items() if k not in ("level", "duration_s", "position_command_m",
                                                           "external_force_n", "variation")}
    return ema_env.simulate_batch(inputs["level"], inputs["duration_s"], inputs["position_command_m"],
                                  inputs["external_force_n"], **kwargs)


def warm_up_reference(inputs: dict[str, Any]) -> None:
    """Two output samples of two scenarios: compiles (or loads) the batch kernel, untimed."""
    short = dict(inputs, duration_s=2.0 / inputs["output_rate_hz"],
                 position_command_m=inputs["position_command_m"][:2, :3],
                 external_force_n=inputs["external_force_n"][:2, :3],
                 faults=inputs["faults"][:2], params=inputs["params"][:2],
                 ambient_temperature_degc=inputs["ambient_temperature_degc"][:2])
    _reference_call(short)


def run_reference(inputs: dict[str, Any]) -> dict[str, Any]:
    """One timed `simulate_batch` of the reference batch."""
    traj, timing = timed(lambda: _reference_call(inputs))
    n = len(inputs["params"])
    out = {**timing, "scenarios": n, "simulated_s": n * inputs["duration_s"],
           "n_diverged": int(np.sum(traj.diverged)), "output_bytes": int(traj.channels.nbytes)}
    del traj
    return out


# ---------------------------------------------------------------------------------------------------------
# profile of one shard

#: How the profiled time of one shard is split: key, description, and the functions whose cumulative time
#: counts (path suffix, function name; a name ending in "*" is a prefix). Within an entry the largest
#: match of each function counts (a function nested in one of the same name is not counted twice).
#: "step_python" is `Engine.step` less the two compiled passes it calls; "disk_writes" is
#: `store.atomic_write` less the checksums it computes.
PROFILE_PARTS: tuple[tuple[str, str, tuple[tuple[str, str], ...]], ...] = (
    ("plant_rk4", "simulation: the plant's RK4 steps (compiled, called by `Engine.step`)",
     (("ema_env/envs/engine.py", "_plant_step_*"),)),
    ("sensor_pass", "simulation: sensors, noise and the per-sample logs (compiled `task_fd.post`)",
     (("ema_env/envs/task_fd.py", "post"),)),
    ("step_python", "simulation: `Engine.step`'s Python around the two passes", ()),
    ("engine_setup", "engine set-up: `Engine(...)`, `start_episodes` (arena copies, mission profiles)",
     (("ema_env/envs/engine.py", "__init__"), ("ema_env/envs/engine.py", "start_episodes"))),
    ("episode_draws", "episode draws (`EpisodeDistribution.sample`)",
     (("ema_env/envs/scenario.py", "sample"),)),
    ("detectability", "detectability labels (`detectable_from_s`)",
     (("ema_env/data/generate.py", "detectable_from_s"),)),
    ("tables", "Arrow tables (`_samples_table`, `_true_table`, `_episodes_table`)",
     (("ema_env/data/generate.py", "_samples_table"), ("ema_env/data/generate.py", "_true_table"),
      ("ema_env/data/generate.py", "_episodes_table"))),
    ("parquet", "Parquet encoding (`store.parquet_bytes`)", (("ema_env/data/store.py", "parquet_bytes"),)),
    ("checksums", "SHA-256 of the files (in `store.atomic_write`)", ()),
    ("disk_writes", "file writes: temporary file, fsync, rename (`store.atomic_write` less its checksum)", ()),
    ("manifest", "manifest and class counts (`_manifest`, `store.write_manifest`)",
     (("ema_env/data/generate.py", "_manifest"), ("ema_env/data/store.py", "write_manifest"))),
)

_Key = tuple[str, int, str]


def _matches(stats: dict[_Key, Any], suffix: str, name: str) -> list[_Key]:
    prefix = name.endswith("*")
    return [k for k in stats
            if Path(k[0]).as_posix().endswith(suffix)
            and (k[2].startswith(name[:-1]) if prefix else k[2] == name)]


def _cumulative(stats: dict[_Key, Any], suffix: str, name: str) -> float:
    return max((stats[k][3] for k in _matches(stats, suffix, name)), default=0.0)


def _called_from(stats: dict[_Key, Any], callees: Sequence[_Key], callers: Sequence[_Key]) -> float:
    """Cumulative time of ``callees`` when called from ``callers`` [s] (cProfile's per-caller edges)."""
    total = 0.0
    for callee in callees:
        edges = stats[callee][4]
        total += sum(edges[c][3] for c in callers if c in edges)
    return total


def breakdown(stats: dict[_Key, Any]) -> dict[str, Any]:
    """The parts of `PROFILE_PARTS` from a `pstats.Stats.stats` dict, with the total (`generate`'s
    cumulative time) and the rest."""
    total = _cumulative(stats, "ema_env/data/generate.py", "generate")
    parts: dict[str, float] = {}
    for key, _, functions in PROFILE_PARTS:
        parts[key] = sum(_cumulative(stats, suffix, name) for suffix, name in functions)
    step = _matches(stats, "ema_env/envs/engine.py", "step")
    passes = _matches(stats, "ema_env/envs/engine.py", "_plant_step_*") + _matches(stats, "ema_env/envs/task_fd.py",
                                                                                   "post")
    parts["step_python"] = max(0.0, sum(stats[k][3] for k in step) - _called_from(stats, passes, step))
    writes = _matches(stats, "ema_env/data/store.py", "atomic_write")
    hashing = [k for k in stats if k[0] == "~" and ("sha256" in k[2] or "hexdigest" in k[2])]
    parts["checksums"] = _called_from(stats, hashing, writes)
    manifest = _matches(stats, "ema_env/data/generate.py", "_manifest") + _matches(stats, "ema_env/data/store.py",
                                                                                  "write_manifest")
    in_manifest = _called_from(stats, writes, manifest)           # counted in the manifest's part already
    parts["disk_writes"] = max(0.0, sum(stats[k][3] for k in writes) - parts["checksums"] - in_manifest)
    other = total - sum(parts.values())
    return {"total_s": total, "parts_s": parts, "other_s": other,
            "shares": {k: (v / total if total > 0 else None) for k, v in {**parts, "other": other}.items()}}


def _shorten_paths(text: str) -> str:
    roots = sorted({str(Path(p).resolve()) for p in sys.path if p and Path(p).is_dir()}, key=len, reverse=True)
    for root in roots:
        text = text.replace(root.rstrip("/") + "/", "")
    return text


def one_shard_recipe(recipe: Recipe, episodes: int) -> Recipe:
    """``recipe`` with ``episodes`` episodes of its first split (at most one shard) and none elsewhere."""
    n = min(episodes, recipe.shard_episodes)
    return dataclasses.replace(recipe, splits=tuple(dataclasses.replace(s, episodes=n if s.name == SPLITS[0] else 0)
                                                    for s in recipe.splits))


def profile_shard(recipe: Recipe, episodes: int, repeats: int, work_dir: Path | None, report: Path) -> dict[str, Any]:
    """One shard at 1 worker: after an untimed run (warm-up), best of ``repeats`` unprofiled runs, then
    ``repeats`` runs under one cProfile profile (each into a fresh directory), split into `PROFILE_PARTS`
    per run (the sum over the runs divided by their number); the top `PROFILE_TOP` entries by cumulative
    time (summed over the runs) written to ``report``."""
    shard = one_shard_recipe(recipe, episodes)
    run_generation(shard, 1, work_dir)
    plain = [run_generation(shard, 1, work_dir) for _ in range(repeats)]
    best = min(plain, key=lambda r: r["wall_s"])
    profiler = cProfile.Profile()
    for _ in range(repeats):
        tmp = Path(tempfile.mkdtemp(prefix="dataset_speed-profile-", dir=work_dir))
        try:
            profiler.enable()
            generate(shard, tmp / "dataset", workers=1, progress=False)
            profiler.disable()
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    stats = pstats.Stats(profiler)
    summed = breakdown(stats.stats)  # type: ignore[attr-defined]
    parts = {"total_s": summed["total_s"] / repeats, "parts_s": {k: v / repeats for k, v in summed["parts_s"].items()},
             "other_s": summed["other_s"] / repeats, "shares": summed["shares"], "profiled_runs": repeats}
    buf = io.StringIO()
    pstats.Stats(profiler, stream=buf).sort_stats("cumulative").print_stats(PROFILE_TOP)
    report.parent.mkdir(parents=True, exist_ok=True)
    report.write_text(f"cProfile of one shard ({best['episodes']} episodes of split {SPLITS[0]}, "
                      f"{best['faulty_episodes']} twins), generate(..., workers=1), {repeats} runs (times summed "
                      f"over them); top {PROFILE_TOP} by cumulative time\n\n" + _shorten_paths(buf.getvalue()))
    return {"episodes": best["episodes"], "faulty_episodes": best["faulty_episodes"],
            "simulated_s": best["simulated_s"], "unprofiled_wall_s": best["wall_s"],
            "unprofiled_cpu_s": best["cpu_s"], "unprofiled_all_wall_s": [r["wall_s"] for r in plain],
            "report": _machine.relative(report), **parts,
            "parts": {k: d for k, d, _ in PROFILE_PARTS}}


# ---------------------------------------------------------------------------------------------------------
# the run


def _best(runs: list[dict[str, Any]]) -> dict[str, Any]:
    best = dict(min(runs, key=lambda r: r["wall_s"]))
    best["all_wall_s"] = [r["wall_s"] for r in runs]
    best["all_cpu_s"] = [r["cpu_s"] for r in runs]
    best["repeats"] = len(runs)
    return best


def _largest(values: Sequence[int | None]) -> int | None:
    known = [v for v in values if v is not None]
    return max(known) if known else None


def _peak_of(runs: list[dict[str, Any]]) -> int | None:
    """The larger of this process's and a worker's peak resident set over a case's repetitions [bytes]."""
    values = [v for r in runs for v in (r["memory"]["self_peak_bytes"], r["memory"]["worker_peak_bytes"])
              if v is not None]
    return max(values) if values else None


def _extrapolate(values: tuple[float, float], episodes: tuple[int, int], n_full: int) -> dict[str, float]:
    """Growth per episode between two sizes, and the value at ``n_full`` episodes (no decrease assumed)."""
    grow = (values[1] - values[0]) / (episodes[1] - episodes[0])
    return {"bytes_per_episode": grow, "full_recipe_bytes": values[1] + max(grow, 0.0) * (n_full - episodes[1])}


def _case(recipe: Recipe, k: int, w: int, runs: list[dict[str, Any]], ref: dict[str, Any], own_ref: dict[str, Any],
          n_cores: int) -> dict[str, Any]:
    """Rates, ratio to the reference ``ref`` (the best of the whole run; ``own_ref``: the best of the
    case's own processes), bytes and memory of one case."""
    best = _best(runs)
    used = min(w, n_cores)
    rate = best["simulated_s"] / best["wall_s"]
    cpu_rate = best["simulated_s"] / best["cpu_s"] if best["cpu_s"] > 0 else None
    per_core = rate / used
    ratio = per_core / ref["simulated_s_per_wall_s"]
    ref_cpu_rate = ref["simulated_s_per_cpu_s"]
    memory = [r["memory"] for r in runs]
    totals = [m["total_peak_sampled_bytes"] for m in memory]
    return {
        "episodes_per_split": k, "workers": w, "cores_counted": used, **_shard_layout(recipe.with_episodes(k)),
        "best": best,
        "simulated_s_per_wall_s": rate, "simulated_s_per_wall_s_per_core": per_core,
        "simulated_s_per_cpu_s": cpu_rate, "episodes_per_s": best["episodes"] / best["wall_s"],
        "cpu_cores_used": best["cpu_s"] / best["wall_s"],
        "ratio_per_core_to_simulate_batch": ratio,
        "ratio_per_core_to_simulate_batch_same_processes": per_core / own_ref["simulated_s_per_wall_s"],
        "reference_same_processes": {k_: own_ref[k_] for k_ in ("wall_s", "cpu_s", "simulated_s_per_wall_s",
                                                                "all_wall_s")},
        "ratio_cpu_time_to_simulate_batch": (cpu_rate / ref_cpu_rate) if cpu_rate and ref_cpu_rate else None,
        "target_met": ratio >= TARGET_RATIO_PER_CORE,
        "bytes_per_episode_s": best["manifest_bytes"] / best["episode_s"],
        "bytes_per_episode_s_by_kind": {kind: v / best["episode_s"]
                                        for kind, v in best["manifest_bytes_by_kind"].items()},
        "bytes_per_simulated_s": best["manifest_bytes"] / best["simulated_s"],
        "peak_rss_bytes": _peak_of(runs),
        "main_peak_bytes": _largest([m["self_peak_bytes"] for m in memory]),
        "worker_peak_bytes": _largest([m["worker_peak_bytes"] for m in memory]),
        "total_peak_sampled_bytes": _largest(totals),
        "ru_maxrss_larger_bytes": max(max(m["ru_maxrss_self_bytes"], m["ru_maxrss_children_bytes"])
                                      for m in memory),
        "runs": runs,
    }


def _reference(runs: list[dict[str, Any]]) -> dict[str, Any]:
    ref = _best(runs)
    ref["simulated_s_per_wall_s"] = ref["simulated_s"] / ref["wall_s"]
    ref["simulated_s_per_cpu_s"] = ref["simulated_s"] / ref["cpu_s"] if ref["cpu_s"] > 0 else None
    return ref


def summarise(cfg: Config, recipe: Recipe, measured: dict[tuple[int, int], list[dict[str, Any]]], n_cores: int
              ) -> dict[str, Any]:
    """Rates, ratios, linearity and memory verdicts of the runs (`measure_run` results by (k, workers))."""
    reference = _reference([m["reference"] for runs in measured.values() for m in runs])
    out_cases = [_case(recipe, k, w, [m["generation"] for m in runs], reference,
                       _reference([m["reference"] for m in runs]), n_cores)
                 for (k, w), runs in sorted(measured.items(), key=lambda item: (item[0][1], item[0][0]))]
    by = {(c["episodes_per_split"], c["workers"]): c for c in out_cases}
    k1, k2 = cfg.sizes
    n_full = sum(s.episodes for s in recipe.splits)
    linearity, memory_growth = {}, {}
    for w in cfg.workers:
        a, b = by[k1, w], by[k2, w]
        na, nb = a["best"]["episodes"], b["best"]["episodes"]
        ta, tb = a["best"]["wall_s"], b["best"]["wall_s"]
        per_a, per_b = ta / na, tb / nb
        median_a = float(np.median(a["best"]["all_wall_s"])) / na
        median_b = float(np.median(b["best"]["all_wall_s"])) / nb
        slope = (tb - ta) / (nb - na)
        fixed = ta - slope * na
        linearity[str(w)] = {
            "episodes": [na, nb], "wall_s": [ta, tb], "wall_s_per_episode": [per_a, per_b],
            "ratio": per_b / per_a, "ratio_of_medians": median_b / median_a,
            "cpu_ratio": (b["best"]["cpu_s"] / nb) / (a["best"]["cpu_s"] / na),
            "fit_fixed_s": fixed, "fit_s_per_episode": slope,
            "full_recipe_episodes": n_full, "full_recipe_wall_s_predicted": fixed + slope * n_full,
            "met": per_b / per_a <= TARGET_LINEARITY}
        growth: dict[str, Any] = {}
        for key in ("peak_rss_bytes", "main_peak_bytes", "total_peak_sampled_bytes"):
            if a[key] is not None and b[key] is not None:
                growth[key] = {"values": [a[key], b[key]], **_extrapolate((a[key], b[key]), (na, nb), n_full)}
        if "main_peak_bytes" in growth:
            workers_peak = (b["worker_peak_bytes"] or 0) * w if w > 1 else 0
            growth["all_processes_full_recipe_bound_bytes"] = (growth["main_peak_bytes"]["full_recipe_bytes"]
                                                               + workers_peak)
        memory_growth[str(w)] = growth

    def largest(key: str) -> int | None:
        values = [c[key] for c in out_cases if c[key] is not None]
        return max(values) if values else None

    def extrapolated(key: str) -> float | None:
        values = [g[key]["full_recipe_bytes"] if isinstance(g[key], dict) else g[key]
                  for g in memory_growth.values() if key in g]
        return max(values) if values else None

    limit = TARGET_PEAK_RSS_BYTES
    within = lambda v: None if v is None else bool(v <= limit)  # noqa: E731
    bound = extrapolated("all_processes_full_recipe_bound_bytes")
    targets = {
        "ratio_per_core": {"threshold": TARGET_RATIO_PER_CORE, "episodes_per_split": k2,
                           "per_workers": {str(w): {"value": by[k2, w]["ratio_per_core_to_simulate_batch"],
                                                    "met": by[k2, w]["target_met"]} for w in cfg.workers}},
        "linearity": {"threshold": TARGET_LINEARITY,
                      "per_workers": {w: {"value": v["ratio"], "met": v["met"]} for w, v in linearity.items()}},
        "peak_rss": {"threshold_bytes": limit, "full_recipe_episodes": n_full,
                     "value_bytes": largest("peak_rss_bytes"), "met": within(largest("peak_rss_bytes")),
                     "all_processes_bytes": largest("total_peak_sampled_bytes"),
                     "all_processes_met": within(largest("total_peak_sampled_bytes")),
                     "main_process_full_recipe_extrapolated_bytes": extrapolated("main_peak_bytes"),
                     "all_processes_full_recipe_bound_bytes": bound,
                     "all_processes_full_recipe_bound_met": within(bound),
                     "ru_maxrss_larger_bytes": largest("ru_maxrss_larger_bytes")},
    }
    full_episode_s = n_full * recipe.duration_s
    big = [c for c in out_cases if c["episodes_per_split"] == k2]
    bytes_per_episode_s = min(c["bytes_per_episode_s"] for c in big)
    disk = {"bytes_per_episode_s": bytes_per_episode_s,
            "bytes_per_episode_s_by_kind": big[0]["bytes_per_episode_s_by_kind"],
            "bytes_per_simulated_s": big[0]["bytes_per_simulated_s"],
            "full_recipe_episode_s": full_episode_s,
            "full_recipe_bytes_extrapolated": bytes_per_episode_s * full_episode_s,
            "same_bytes_at_every_worker_count": len({c["best"]["manifest_bytes"] for c in big}) == 1}
    return {"reference": reference, "cases": out_cases, "linearity": linearity, "memory_growth": memory_growth,
            "disk": disk, "targets": targets}


def machine_info() -> dict[str, Any]:
    """Platform, CPU, library versions, load and the thread settings of this run."""
    return _machine.machine_info({"ema_env": ema_env.__version__, "numpy": np.__version__,
                                  "numba": numba.__version__, "pyarrow": pyarrow.__version__})


def _sources_hash_now() -> str | None:
    compute = getattr(numba_cache, "_sources_hash", None)
    return compute() if compute is not None else None


def measure_run(k: int, workers: int, work_dir: Path | None) -> dict[str, Any]:
    """One repetition, in this process (a fresh one, `run_child`): the warm-up (the reference's batch
    kernel and a generation of one episode per split at ``workers``), the reference, then the generation
    of ``k`` episodes per split at ``workers``."""
    recipe = load_recipe(RECIPE_PATH)
    inputs = reference_inputs(recipe.shard_episodes, recipe.duration_s, 1.0 / recipe.sample_period_s)
    warm_up_reference(inputs)
    run_generation(recipe.with_episodes(1), workers, work_dir)
    reference = run_reference(inputs)
    generation = run_generation(recipe.with_episodes(k), workers, work_dir)
    return {"episodes_per_split": k, "workers": workers, "pid": os.getpid(),
            "sources_hash": numba_cache.SOURCES_HASH, "sources_hash_end": _sources_hash_now(),
            "reference": reference, "generation": generation}


def run_child(k: int, workers: int, work_dir: Path | None) -> dict[str, Any]:
    """`measure_run` in a fresh process (this script with ``--child-run``), so that every run starts from
    the same state, as one ``ema-env generate`` does; its output is inherited, its result read back. If
    the package's sources changed while it ran (its workers would have compiled in the timed run), it is
    run again, up to `SOURCE_CHANGE_RETRIES` times."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child-run", str(k), str(workers)]
    cmd += ["--work-dir", str(work_dir)] if work_dir is not None else []
    for attempt in range(1, SOURCE_CHANGE_RETRIES + 2):
        with tempfile.TemporaryDirectory(prefix="dataset_speed-child-") as tmp:
            out = Path(tmp) / "result.json"
            proc = subprocess.run([*cmd, "--child-out", str(out)], check=False, timeout=CHILD_TIMEOUT_S)
            if proc.returncode != 0:
                raise RuntimeError(f"the measuring process ({k} episodes per split, {_workers(workers)}) failed "
                                   f"({proc.returncode})")
            result = json.loads(out.read_text())
        result["attempts"] = attempt
        result["sources_changed"] = result["sources_hash_end"] not in (None, result["sources_hash"])
        if not result["sources_changed"] or attempt > SOURCE_CHANGE_RETRIES:
            break
        print(f"    the package's sources changed during the run: again ({attempt}/{SOURCE_CHANGE_RETRIES})",
              flush=True)
    return result


def run_all(cfg: Config, profile_out: Path, work_dir: Path | None = None) -> dict[str, Any]:
    """The rounds of runs (each in a fresh process), the profile; the JSON-ready result."""
    recipe = load_recipe(RECIPE_PATH)
    n_cores = cores()
    rate_hz = 1.0 / recipe.sample_period_s
    meta: dict[str, Any] = {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "quick": cfg.quick, "repeats": cfg.repeats, "sizes_episodes_per_split": list(cfg.sizes),
        "workers": list(cfg.workers), "cores": n_cores, **machine_info(),
        "recipe": {"path": _machine.relative(RECIPE_PATH), "name": recipe.name, "hash": recipe.hash,
                   "duration_s": recipe.duration_s, "sample_period_s": recipe.sample_period_s,
                   "shard_episodes": recipe.shard_episodes, "healthy_twins_stored": recipe.healthy_twins,
                   "episodes": {s.name: s.episodes for s in recipe.splits}},
        "work_dir": str(work_dir or tempfile.gettempdir()),
        "sources_hash_start": numba_cache.SOURCES_HASH,
        "timing": "time.perf_counter; cpu_s = user + system time of the measuring process and its children "
                  "(resource.getrusage RUSAGE_SELF + RUSAGE_CHILDREN), the workers being joined by generate; "
                  "every run in a fresh process after an untimed warm-up, the reference timed just before the "
                  "generation; best (shortest wall time) of the repetitions, made in rounds of every case",
        "definitions": {
            "simulated_s": "episodes × duration + faulty episodes × duration (their healthy twins)",
            "per_core": "simulated_s per wall second / min(workers, cores)",
            "ratio_per_core_to_simulate_batch": "per_core / simulate_batch's simulated s per wall s (best of "
                                                "all its repetitions in this run)",
            "linearity": "(wall s per episode at the larger size) / (wall s per episode at the smaller)",
            "peak_rss_bytes": "the larger of the measuring process's VmHWM (reset before each run) and a "
                              "worker's VmHWM, over the repetitions",
            "bytes_per_episode_s": "sum of the manifest's file sizes / (episodes × duration)"},
    }
    t0 = time.perf_counter()
    stage = lambda name: print(f"[{time.perf_counter() - t0:6.1f} s] {name}", flush=True)  # noqa: E731
    import kernel_speed  # the reference's scenarios

    meta["reference"] = {"how": "ema_env.simulate_batch(level='full', ..., output_rate_hz=1/sample_period_s, "
                                "on_blowup='flag'), inputs held on the output grid",
                         "scenarios": recipe.shard_episodes, "duration_s": recipe.duration_s,
                         "output_rate_hz": rate_hz, "variation": kernel_speed.BATCH_VARIATION}
    measured: dict[tuple[int, int], list[dict[str, Any]]] = {(k, w): [] for w in cfg.workers for k in cfg.sizes}
    for r in range(cfg.repeats):
        for w in cfg.workers:
            for k in (cfg.sizes if r % 2 == 0 else tuple(reversed(cfg.sizes))):
                stage(f"round {r + 1}/{cfg.repeats}: {k} episodes per split, {_workers(w)} (a fresh process)")
                measured[k, w].append(run_child(k, w, work_dir))
    result = {"meta": meta, **summarise(cfg, recipe, measured, n_cores)}
    children = [m for runs in measured.values() for m in runs]
    meta["runs_repeated_after_a_source_change"] = sum(m["attempts"] - 1 for m in children)
    meta["runs_with_a_source_change"] = sum(bool(m["sources_changed"]) for m in children)
    stage("profile of one shard")
    result["profile"] = profile_shard(recipe, cfg.profile_episodes or recipe.shard_episodes, cfg.repeats,
                                      work_dir, profile_out)
    stage("done")
    meta["sources_hash_end"] = _sources_hash_now()
    meta["sources_changed_during_run"] = meta["sources_hash_end"] not in (None, meta["sources_hash_start"])
    meta["sources_hashes_seen"] = sorted({h for m in children for h in (m["sources_hash"], m["sources_hash_end"])
                                          if h is not None})
    try:
        meta["load_average_end_1_5_15_min"] = list(os.getloadavg())
    except OSError:
        pass
    meta["total_runtime_s"] = time.perf_counter() - t0
    return result


# ---------------------------------------------------------------------------------------------------------
# report


def _si(value: float | None, unit: str = "") -> str:
    """A number with an SI prefix (k, M, G), 3 significant digits."""
    if value is None:
        return "—"
    for factor, prefix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(value) >= factor:
            return f"{value / factor:.3g} {prefix}{unit}"
    return f"{value:.3g} {unit}".rstrip()


def _met(flag: bool | None) -> str:
    return "n/a" if flag is None else ("yes" if flag else "**no**")


def _workers(w: int) -> str:
    return f"{w} worker{'s' if w != 1 else ''}"


def render_table(result: dict[str, Any]) -> str:
    """The Markdown tables of a result (as written to the JSON): rates, targets, then bytes on disk."""
    meta, ref, cases, targets = (result[k] for k in ("meta", "reference", "cases", "targets"))
    lines = ["| Run | Episodes (twins) | Simulated s | Wall | Simulated s/s | Per core | Episodes/s | "
             "vs `simulate_batch` per core | Met | CPU used | Peak RSS: largest process / all |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    rate = ref["simulated_s_per_wall_s"]
    lines.append(f"| `simulate_batch`, {ref['scenarios']} scenarios × {meta['reference']['duration_s']:g} s, "
                 f"{meta['reference']['output_rate_hz']:g} Hz (reference) | {ref['scenarios']} | "
                 f"{ref['simulated_s']:.4g} | {ref['wall_s']:.3g} s | {rate:.4g} | {rate:.4g} | — | 1× | — | "
                 f"{ref['cpu_s'] / ref['wall_s']:.2f} | — |")
    for c in cases:
        b = c["best"]
        lines.append(f"| generate, {_workers(c['workers'])}, {c['episodes_per_split']} per split "
                     f"({c['shards']} shard{'s' if c['shards'] != 1 else ''}) | {b['episodes']} "
                     f"({b['faulty_episodes']}) | {b['simulated_s']:.4g} | {b['wall_s']:.3g} s | "
                     f"{c['simulated_s_per_wall_s']:.4g} | {c['simulated_s_per_wall_s_per_core']:.4g} | "
                     f"{c['episodes_per_s']:.3g} | {c['ratio_per_core_to_simulate_batch']:.2f}× | "
                     f"{_met(c['target_met'])} | {c['cpu_cores_used']:.2f} | {_si(c['peak_rss_bytes'], 'B')} / "
                     f"{_si(c['total_peak_sampled_bytes'], 'B')} |")
    lin, mem = result["linearity"], result["memory_growth"]
    lines += ["", "| Target | Measured | Threshold | Met |", "|---|---|---|---|"]
    k2 = targets["ratio_per_core"]["episodes_per_split"]
    for w, t in targets["ratio_per_core"]["per_workers"].items():
        lines.append(f"| generation per core / `simulate_batch`, {_workers(int(w))}, {k2} per split | "
                     f"{t['value']:.2f}× | ≥ {targets['ratio_per_core']['threshold']:g}× | {_met(t['met'])} |")
    for w, v in lin.items():
        (na, nb), (pa_, pb_) = v["episodes"], v["wall_s_per_episode"]
        median = f", median of the repetitions {v['ratio_of_medians']:.2f}" if "ratio_of_medians" in v else ""
        lines.append(f"| wall time per episode at {nb} / at {na} episodes, {_workers(int(w))} | "
                     f"{v['ratio']:.2f} ({pa_ * 1e3:.3g} → {pb_ * 1e3:.3g} ms{median}; fit {v['fit_fixed_s']:.2g} s + "
                     f"{v['fit_s_per_episode'] * 1e3:.3g} ms/episode) | ≤ {TARGET_LINEARITY:g} | {_met(v['met'])} |")
    p = targets["peak_rss"]
    limit = f"≤ {_si(p['threshold_bytes'], 'B')}"

    def growth(key: str) -> str:
        return "; ".join(f"{_workers(int(w))}: {_si(g[key]['values'][0], 'B')} → {_si(g[key]['values'][1], 'B')}"
                         for w, g in mem.items() if key in g)

    def at_full(key: str) -> str:
        return "; ".join(f"{_workers(int(w))}: {_si(g[key]['full_recipe_bytes'], 'B')}" for w, g in mem.items()
                         if key in g)

    lines.append(f"| peak RSS, largest process ({growth('peak_rss_bytes')}) | {_si(p['value_bytes'], 'B')} | "
                 f"{limit} | {_met(p['met'])} |")
    lines.append(f"| peak RSS, all processes ({growth('total_peak_sampled_bytes')}) | "
                 f"{_si(p['all_processes_bytes'], 'B')} | {limit} | {_met(p['all_processes_met'])} |")
    per_episode = "; ".join(f"{_workers(int(w))}: {_si(g['main_peak_bytes']['values'][0], 'B')} → "
                            f"{_si(g['main_peak_bytes']['values'][1], 'B')}, "
                            f"{_si(g['main_peak_bytes']['bytes_per_episode'], 'B')}/episode"
                            for w, g in mem.items() if "main_peak_bytes" in g)
    lines.append(f"| the generating process alone ({per_episode}), extrapolated to the full recipe "
                 f"({p['full_recipe_episodes']} episodes): {at_full('main_peak_bytes')} | "
                 f"{_si(p['main_process_full_recipe_extrapolated_bytes'], 'B')} | — | — |")
    bound = "; ".join(f"{_workers(int(w))}: {_si(g['all_processes_full_recipe_bound_bytes'], 'B')}"
                      for w, g in mem.items() if "all_processes_full_recipe_bound_bytes" in g)
    lines.append(f"| all processes for the full recipe, bound: the generating process extrapolated + the "
                 f"workers' peaks ({bound}) | {_si(p['all_processes_full_recipe_bound_bytes'], 'B')} | {limit} | "
                 f"{_met(p['all_processes_full_recipe_bound_met'])} |")
    d = result["disk"]
    kinds = d["bytes_per_episode_s_by_kind"]
    lines += ["", "| Bytes on disk per stored simulated second | " + " | ".join(kinds) + " | all |",
              "|---|" + "---|" * (len(kinds) + 1),
              f"| {k2} episodes per split | " + " | ".join(_si(v, "B") for v in kinds.values())
              + f" | {_si(d['bytes_per_episode_s'], 'B')} |"]
    prof = result.get("profile")
    load = meta["load_average_1_5_15_min"]
    load_s = f", load average {load[0]:.2f} at start" if load else ""
    end = meta.get("load_average_end_1_5_15_min")
    load_s += f" ({end[0]:.2f} at the end)" if end else ""
    ver = meta["versions"]
    rec = meta["recipe"]
    foot = (f"{meta['cpu_model']}, {meta['logical_cpus']} logical CPUs ({meta['cores']} usable){load_s}; one "
            f"thread per process; numba {ver['numba']}, numpy {ver['numpy']}, pyarrow {ver['pyarrow']}; recipe "
            f"`{rec['name']}` shrunk to k episodes per split ({rec['duration_s']:g} s each, "
            f"{rec['shard_episodes']} a shard), written to a fresh directory per run; each run in a fresh process "
            f"after a warm-up, best of {meta['repeats']} rounds of every case (wall clock); {meta['date'][:10]}"
            f"{' (quick run)' if meta['quick'] else ''}. Simulated s count the healthy twins of the faulty "
            f"episodes (not stored); per core = simulated s/s ÷ min(workers, usable CPUs); CPU used = CPU "
            f"time of the process and its workers ÷ wall time; peak RSS = the larger of the generating process's "
            f"and a worker's own peak (`/proc` VmHWM), all = the largest sum of the resident sets of the process "
            f"and its workers, sampled every {MEMORY_SAMPLE_S * 1e3:g} ms. The full recipe would take "
            f"{_si(d['full_recipe_bytes_extrapolated'], 'B')} on disk "
            f"({d['full_recipe_episode_s']:g} stored simulated s).")
    if prof:
        share = prof["shares"]
        named = {"simulation": share["plant_rk4"] + share["sensor_pass"] + share["step_python"],
                 "RK4": share["plant_rk4"], "sensor pass": share["sensor_pass"],
                 "engine set-up": share["engine_setup"], "tables": share["tables"], "Parquet": share["parquet"],
                 "checksums": share["checksums"], "file writes": share["disk_writes"],
                 "draws": share["episode_draws"] + share["detectability"] + share["manifest"]}
        foot += (f" One shard under cProfile ({prof['episodes']} episodes + {prof['faulty_episodes']} twins, "
                 f"1 worker, {prof['total_s']:.3g} s a run over {prof.get('profiled_runs', 1)} runs; "
                 f"{prof['unprofiled_wall_s']:.3g} s unprofiled): "
                 f"simulation {named['simulation']:.0%} (RK4 steps {named['RK4']:.0%}, sensor pass and sample "
                 f"logs {named['sensor pass']:.0%}), engine set-up {named['engine set-up']:.0%}, tables "
                 f"{named['tables']:.0%}, Parquet encoding {named['Parquet']:.0%}, checksums "
                 f"{named['checksums']:.0%}, file writes {named['file writes']:.0%}, episode draws, detectability "
                 f"labels and manifest {named['draws']:.0%}, the rest "
                 f"{share['other']:.0%}.")
    if meta.get("runs_with_a_source_change"):
        foot += (f" The package's sources changed during {meta['runs_with_a_source_change']} of the runs even "
                 f"after retries: their timings may include numba compilation.")
    elif meta.get("runs_repeated_after_a_source_change"):
        foot += (f" {meta['runs_repeated_after_a_source_change']} run(s) were made again because the package's "
                 f"sources changed while they ran.")
    return "\n".join(lines) + "\n\n" + foot


# ---------------------------------------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: run, write the JSON and the profile, print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="tiny sizes, for a smoke test")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help=f"JSON output (default {_machine.relative(DEFAULT_OUT)})")
    parser.add_argument("--profile-out", type=Path, default=None,
                        help="cProfile report (default: beside --out, <stem>_profile.txt)")
    parser.add_argument("--work-dir", type=Path, default=None,
                        help="where the generated datasets go, one temporary directory per run, removed "
                             "afterwards (default: the system's temporary directory)")
    parser.add_argument("--table", type=Path, default=None, metavar="JSON",
                        help="print the tables of an existing result and exit")
    parser.add_argument("--child-run", type=int, nargs=2, default=None, metavar=("K", "WORKERS"),
                        help=argparse.SUPPRESS)
    parser.add_argument("--child-out", type=Path, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.table is not None:
        print(render_table(json.loads(args.table.read_text())))
        return 0
    if args.child_run is not None:
        k, workers = args.child_run
        args.child_out.write_text(json.dumps(_machine.json_ready(measure_run(k, workers, args.work_dir))))
        return 0
    cfg = Config.smoke() if args.quick else Config.full()
    profile_out = args.profile_out or args.out.with_name(f"{args.out.stem}_profile.txt")
    if args.work_dir is not None:
        args.work_dir.mkdir(parents=True, exist_ok=True)
    result = _machine.json_ready(run_all(cfg, profile_out, args.work_dir))
    _machine.write_result(result, args.out, render_table, also=profile_out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
