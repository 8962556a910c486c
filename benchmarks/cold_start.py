"""Cold start of the package: the time of a first run on a machine, which compiles with numba, and of a
second run, which loads the compiled code from the cache.

Every stage runs in a child process (``sys.executable -c``), twice with the same cache directory:

1. *cold*: ``EMA_ENV_CACHE_DIR`` set to a fresh, empty temporary directory, so that every compiled
   function of the package is compiled (`ema_env.numba_cache` caches all of them under that directory);
2. *warm*: the same command again with the cache the cold run filled.

Stages: ``simulate_<level>`` for each model level (``ema_env.simulate`` of 0.1 s with a 10 mm step at
10 ms), ``env_first_steps`` (``gymnasium.make``, ``reset`` and one ``step`` of both environments in one
process) and ``reproduce`` (``python -m ema_env reproduce --out DIR``, with the figures when matplotlib is
installed). For each run the parent records the child's wall time (`time.perf_counter` around it), its CPU
time (user + system, from `resource.getrusage` ``RUSAGE_CHILDREN`` before and after, which also counts
the processes the child waited for) and its return code; a stage that fails stops the
script with its stderr shown. The child records which functions numba compiled and for how long, with
numba's event recorder (``numba.core.event.install_recorder("numba:compile")``): compiles nest (a
function compiles the ones it calls), so each compile that starts outside any other is listed with its
inclusive time, and the nested ones are counted under it. A cache hit fires no compile event, so a warm
run should list none.

If the package's sources change between the cold and the warm run of a stage (`SOURCES_HASH` names the
cache's sub-directory, so the warm run would compile again), the pair is run again.

Writes ``benchmarks/results/cold_start.json`` and prints a Markdown table (`render_table`). Run from the
repository root:

    python benchmarks/cold_start.py             # about 2 minutes: each cold stage compiles for 10-30 s
    python benchmarks/cold_start.py --quick     # simulate_functional only, about 20 s
    python benchmarks/cold_start.py --table benchmarks/results/cold_start.json   # the table again
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import importlib.util
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import _machine  # (first: one thread for every numerical library, inherited by the children)

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "benchmarks" / "results" / "cold_start.json"

LEVELS = ("functional", "basic", "advanced", "full")
ENV_IDS = ("ema_env/FaultDetection-v0", "ema_env/FaultTolerantControl-v0")

#: Targets: CPU seconds of a cold run (simulate, first env steps), wall seconds of a warm run, wall seconds
#: of a cold `reproduce`.
TARGET_COLD_CPU_S = 20.0
TARGET_WARM_WALL_S = 2.0
TARGET_REPRODUCE_COLD_WALL_S = 90.0
#: Longest a child may run [s] before the script gives up on it.
CHILD_TIMEOUT_S = 1800.0
#: How often a cold/warm pair is run again when the sources changed between its two runs.
SOURCE_CHANGE_RETRIES = 2

#: The child's prelude and epilogue around a stage's code: numba's compile events recorded from before
#: the package is imported, and the compiles paired into a breakdown written as JSON to ``BREAKDOWN``.
CHILD_TEMPLATE = '''\
import json, sys, time
_t0 = time.perf_counter()
from numba.core import event as _event

def _breakdown(buffer):
    top, nested, stack = [], {{}}, []
    for stamp, ev in buffer:
        if ev.kind != "numba:compile":
            continue
        dispatcher = ev.data["dispatcher"]
        func = getattr(dispatcher, "py_func", None)
        name = (f"{{func.__module__}}.{{func.__qualname__}}" if func is not None else repr(dispatcher))
        if ev.status == _event.EventStatus.START:
            stack.append((stamp, name, str(ev.data.get("args")), len(stack)))
            if len(stack) > 1:
                nested[name] = nested.get(name, 0) + 1
                top[-1]["nested_compiles"] += 1
            else:
                top.append({{"function": name, "args": str(ev.data.get("args")), "seconds": None,
                            "nested_compiles": 0}})
        else:
            start, start_name, _, depth = stack.pop()
            if start_name != name:
                raise RuntimeError(f"unpaired compile events: {{start_name}} / {{name}}")
            if depth == 0:
                top[-1]["seconds"] = stamp - start
    if stack:
        raise RuntimeError(f"compiles still open at the end: {{[s[1] for s in stack]}}")
    return top, nested

_rec = None
try:
    with _event.install_recorder("numba:compile") as _rec:
{body}
finally:
    _out = {{"child_s": time.perf_counter() - _t0}}
    if _rec is not None:
        _out["compiles"], _out["nested"] = _breakdown(_rec.buffer)
    try:
        from ema_env import numba_cache as _nc
        _out["cache_dir"] = str(_nc.cache_dir())
        _out["sources_hash"] = _nc.SOURCES_HASH
    except Exception as _e:
        _out["cache_dir_error"] = repr(_e)
    with open({breakdown!r}, "w") as _f:
        json.dump(_out, _f)
'''

SIMULATE_BODY = '''\
import ema_env
ema_env.simulate(level={level!r}, duration_s=0.1, position_command_m=lambda t: 0.01 * (t >= 0.01))
'''

ENV_BODY = f'''\
import gymnasium as gym
import ema_env
for env_id in {ENV_IDS!r}:
    env = gym.make(env_id)
    env.reset(seed=0)
    env.step(env.action_space.sample())
'''

#: ``python -m ema_env reproduce``, as ``python -m`` runs it (runpy), so that the prelude records it.
REPRODUCE_BODY = '''\
import runpy
sys.argv = ["python -m ema_env", "reproduce", "--out", {out!r}{extra}]
runpy.run_module("ema_env", run_name="__main__", alter_sys=True)
'''


@dataclass(frozen=True)
class Stage:
    """One measured stage: its name, what it runs, and its targets."""

    name: str
    description: str
    kind: str                        # "simulate", "env" or "reproduce"
    level: str | None = None
    cold_cpu_target_s: float | None = None
    cold_wall_target_s: float | None = None
    warm_wall_target_s: float | None = None
    note: str | None = None

    def body(self, scratch: Path, figures: bool) -> str:
        """The stage's code, run between the child's prelude and epilogue."""
        if self.kind == "simulate":
            return SIMULATE_BODY.format(level=self.level)
        if self.kind == "env":
            return ENV_BODY
        out = scratch / "reproduce_out"
        return REPRODUCE_BODY.format(out=str(out), extra="" if figures else ', "--no-figures"')


def build_stages(quick: bool, figures: bool) -> list[Stage]:
    """The stages of a run, in the order measured (``quick``: ``simulate_functional`` only)."""
    stages = [Stage(f"simulate_{lv}", f"`ema_env.simulate(level={lv!r}, duration_s=0.1, ...)`", "simulate",
                    level=lv, cold_cpu_target_s=TARGET_COLD_CPU_S, warm_wall_target_s=TARGET_WARM_WALL_S)
              for lv in LEVELS]
    if quick:
        return stages[:1]
    stages.append(Stage("env_first_steps", "`gym.make`, `reset`, one `step` of both environments", "env",
                        cold_cpu_target_s=TARGET_COLD_CPU_S, warm_wall_target_s=TARGET_WARM_WALL_S))
    stages.append(Stage("reproduce", "`python -m ema_env reproduce --out DIR`"
                        + ("" if figures else " `--no-figures`"), "reproduce",
                        cold_wall_target_s=TARGET_REPRODUCE_COLD_WALL_S,
                        note="no warm target: reproduce simulates every scenario of the paper for real"))
    return stages


# ---------------------------------------------------------------------------------------------------------
# one child


def _tree_size(path: Path) -> tuple[int, int]:
    """Number of files and bytes under ``path``."""
    files = [p for p in path.rglob("*") if p.is_file()]
    return len(files), sum(p.stat().st_size for p in files)


def run_child(stage: Stage, cache: Path, scratch: Path, figures: bool, label: str) -> dict[str, Any]:
    """Run ``stage`` once in a child with ``EMA_ENV_CACHE_DIR=cache``: wall, CPU, memory, return code and
    the child's compile breakdown. Exits the script (status 1, stderr shown) if the child fails."""
    breakdown_path = scratch / f"{stage.name}_{label}_compiles.json"
    body = "\n".join("        " + line if line else "" for line in stage.body(scratch, figures).splitlines())
    code = CHILD_TEMPLATE.format(body=body, breakdown=str(breakdown_path))
    env = dict(os.environ, EMA_ENV_CACHE_DIR=str(cache))
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-c", code], cwd=scratch, env=env, capture_output=True, text=True,
                              timeout=CHILD_TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired as exc:
        err = exc.stderr.decode() if isinstance(exc.stderr, bytes) else (exc.stderr or "")
        sys.stderr.write(err[-6000:])
        raise SystemExit(f"cold_start: stage {stage.name} ({label}) ran past {CHILD_TIMEOUT_S:g} s") from None
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    user = after.ru_utime - before.ru_utime
    system = after.ru_stime - before.ru_stime
    if proc.returncode != 0:
        sys.stderr.write(f"--- stdout of {stage.name} ({label}) ---\n{proc.stdout[-3000:]}\n"
                         f"--- stderr of {stage.name} ({label}) ---\n{proc.stderr[-8000:]}\n")
        raise SystemExit(f"cold_start: stage {stage.name} ({label}) failed with return code {proc.returncode}")
    child = json.loads(breakdown_path.read_text())
    cache_dir = child.get("cache_dir")
    if cache_dir is None or not Path(cache_dir).resolve().is_relative_to(cache.resolve()):
        raise SystemExit(f"cold_start: stage {stage.name} ({label}) cached its code in {cache_dir!r}, not under "
                         f"{cache} ({child.get('cache_dir_error', 'EMA_ENV_CACHE_DIR ignored?')})")
    compiles = sorted(child.get("compiles", []), key=lambda c: -(c["seconds"] or 0.0))
    n_files, n_bytes = _tree_size(cache)
    return {
        "wall_s": wall, "cpu_s": user + system, "user_s": user, "sys_s": system,
        "cpu_share": (user + system) / wall if wall > 0 else None,
        "child_s": child.get("child_s"),
        "returncode": proc.returncode,
        "sources_hash": child.get("sources_hash"),
        "cache_dir": cache_dir,
        "cache_files_after": n_files, "cache_bytes_after": n_bytes,
        "compile_s": sum(c["seconds"] or 0.0 for c in compiles),
        "n_compiles": len(compiles) + sum(child.get("nested", {}).values()),
        "compiles": _group(compiles),
        "nested": dict(sorted(child.get("nested", {}).items(), key=lambda kv: (-kv[1], kv[0]))),
        "stderr_tail": proc.stderr[-1500:],
    }


def _group(compiles: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The top-level compiles grouped by function: signatures, inclusive seconds, nested compiles."""
    by_name: dict[str, dict[str, Any]] = {}
    for c in compiles:
        g = by_name.setdefault(c["function"], {"function": c["function"], "signatures": 0, "seconds": 0.0,
                                               "nested_compiles": 0, "args": []})
        g["signatures"] += 1
        g["seconds"] += c["seconds"] or 0.0
        g["nested_compiles"] += c["nested_compiles"]
        g["args"].append(c["args"])
    return sorted(by_name.values(), key=lambda g: -g["seconds"])


def _at_most(value: float, limit: float | None) -> bool | None:
    return None if limit is None else bool(value <= limit)


def measure_stage(stage: Stage, figures: bool, log=print) -> dict[str, Any]:
    """The cold and the warm run of ``stage``, each in a fresh scratch directory, and the verdicts."""
    attempts = 0
    while True:
        attempts += 1
        with tempfile.TemporaryDirectory(prefix=f"ema_cold_{stage.name}_") as tmp:
            tmp_path = Path(tmp)
            cache = tmp_path / "cache"
            cache.mkdir()
            cold_dir, warm_dir = tmp_path / "cold", tmp_path / "warm"
            cold_dir.mkdir()
            warm_dir.mkdir()
            cold = run_child(stage, cache, cold_dir, figures, "cold")
            log(f"  {stage.name} cold: {cold['wall_s']:.1f} s wall, {cold['cpu_s']:.1f} CPU-s, "
                f"{cold['compile_s']:.1f} s compiling")
            warm = run_child(stage, cache, warm_dir, figures, "warm")
            log(f"  {stage.name} warm: {warm['wall_s']:.2f} s wall, {warm['cpu_s']:.2f} CPU-s, "
                f"{len(warm['compiles'])} compiles")
        if cold["sources_hash"] == warm["sources_hash"]:
            break
        if attempts > SOURCE_CHANGE_RETRIES:
            raise SystemExit(f"cold_start: the package's sources kept changing during stage {stage.name}")
        log(f"  {stage.name}: the sources changed between the two runs "
            f"({cold['sources_hash']} -> {warm['sources_hash']}); again")
    targets = {
        "cold_cpu_s": {"limit": stage.cold_cpu_target_s, "value": cold["cpu_s"],
                       "met": _at_most(cold["cpu_s"], stage.cold_cpu_target_s)},
        "cold_wall_s": {"limit": stage.cold_wall_target_s, "value": cold["wall_s"],
                        "met": _at_most(cold["wall_s"], stage.cold_wall_target_s)},
        "warm_wall_s": {"limit": stage.warm_wall_target_s, "value": warm["wall_s"],
                        "met": _at_most(warm["wall_s"], stage.warm_wall_target_s)},
    }
    targets = {k: v for k, v in targets.items() if v["limit"] is not None}
    flags = [t["met"] for t in targets.values()]
    return {"name": stage.name, "description": stage.description, "note": stage.note, "attempts": attempts,
            "cold": cold, "warm": warm, "targets": targets, "met": all(flags) if flags else None}


# ---------------------------------------------------------------------------------------------------------
# report


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def machine_info() -> dict[str, Any]:
    """Platform, CPU, library versions, load and the thread settings of this run."""
    return _machine.machine_info({d: _version(d) for d in ("ema-env", "numba", "llvmlite", "numpy", "gymnasium",
                                                           "matplotlib")})


def _s(value: float | None) -> str:
    if value is None:
        return "—"
    return f"{value:.2f} s" if value < 10 else f"{value:.1f} s"


def _met(flag: bool | None) -> str:
    return "—" if flag is None else ("yes" if flag else "**no**")


def _target_text(targets: dict[str, Any], note: str | None) -> str:
    names = {"cold_cpu_s": "cold ≤ {:g} CPU-s", "cold_wall_s": "cold ≤ {:g} s wall",
             "warm_wall_s": "warm ≤ {:g} s wall"}
    parts = [names[k].format(t["limit"]) for k, t in targets.items()]
    if note and "warm_wall_s" not in targets:
        parts.append("no warm target")
    return "; ".join(parts) or "—"


def render_table(result: dict[str, Any]) -> str:
    """The Markdown table of a result (as written to the JSON), a line on the machine, and the longest
    compile of each stage."""
    meta = result["meta"]
    lines = ["| Stage | Cold wall | Cold CPU | Warm wall | Target | Met |", "|---|---|---|---|---|---|"]
    longest = []
    for st in result["stages"]:
        cold, warm = st["cold"], st["warm"]
        lines.append(f"| `{st['name']}` | {_s(cold['wall_s'])} | {_s(cold['cpu_s'])} | {_s(warm['wall_s'])} | "
                     f"{_target_text(st['targets'], st.get('note'))} | {_met(st['met'])} |")
        if cold["compiles"]:
            top = cold["compiles"][0]
            n = len(cold["compiles"])
            longest.append(f"`{st['name']}` {cold['compile_s']:.1f} s ({n} top-level compile{'s' if n > 1 else ''}, "
                           f"longest `{top['function'].removeprefix('ema_env.')}` {top['seconds']:.1f} s)")
    load = meta.get("load_average_1_5_15_min")
    load_s = f", load average {load[0]:.2f} at start" if load else ""
    ver = meta["versions"]
    figures = "with figures" if meta.get("figures") else "`--no-figures` (matplotlib not installed)"
    lines += ["", f"{meta['cpu_model']}, {meta['logical_cpus']} logical CPUs{load_s}; Python {meta['python']}, "
              f"numba {ver.get('numba')}, llvmlite {ver.get('llvmlite')}; each run a fresh process, the cold one "
              f"with an empty `EMA_ENV_CACHE_DIR`, the warm one with the cache it filled; CPU = user + system "
              f"time of the child; reproduce {figures}; {meta['date'][:10]}"
              f"{' (quick run)' if meta.get('quick') else ''}."]
    if longest:
        lines += ["", "Numba compile time of the cold runs: " + "; ".join(longest) + "."]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------------


def run_all(quick: bool, figures: bool) -> dict[str, Any]:
    """Every stage; the JSON-ready result."""
    meta: dict[str, Any] = {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "quick": quick, "figures": figures, **machine_info(),
        "executable": sys.executable,
        "timing": "wall: time.perf_counter around the child process; cpu: user + system seconds of the child "
                  "(resource.getrusage RUSAGE_CHILDREN before and after; the child's own waited-for children "
                  "included); compiles: numba.core.event 'numba:compile' events recorded in the child, paired "
                  "per dispatcher, inclusive seconds of the compiles that start outside any other",
        "cache": "cold: EMA_ENV_CACHE_DIR set to a fresh empty directory; warm: the same directory, filled by "
                 "the cold run",
        "targets": {"cold_cpu_s": TARGET_COLD_CPU_S, "warm_wall_s": TARGET_WARM_WALL_S,
                    "reproduce_cold_wall_s": TARGET_REPRODUCE_COLD_WALL_S},
    }
    t0 = time.perf_counter()
    stage_log = lambda text: print(f"[{time.perf_counter() - t0:6.1f} s] {text}", flush=True)  # noqa: E731
    stages = []
    for stage in build_stages(quick, figures):
        stage_log(f"{stage.name}")
        stages.append(measure_stage(stage, figures, log=stage_log))
    try:
        meta["load_average_end_1_5_15_min"] = list(os.getloadavg())
    except OSError:
        pass
    meta["total_runtime_s"] = time.perf_counter() - t0
    flags = [s["met"] for s in stages if s["met"] is not None]
    return {"meta": meta, "stages": stages, "all_met": all(flags)}


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: run, write the JSON, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="simulate_functional only, for a smoke test")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"JSON output (default {DEFAULT_OUT})")
    parser.add_argument("--table", type=Path, default=None, metavar="JSON",
                        help="print the table of an existing result and exit")
    parser.add_argument("--no-figures", action="store_true",
                        help="run reproduce with --no-figures (the default when matplotlib is missing)")
    args = parser.parse_args(argv)
    if args.table is not None:
        print(render_table(json.loads(args.table.read_text())))
        return 0
    figures = not args.no_figures and importlib.util.find_spec("matplotlib") is not None
    if not figures and not args.no_figures:
        print("matplotlib is not installed: reproduce runs with --no-figures", flush=True)
    result = run_all(args.quick, figures)
    _machine.write_result(result, args.out, render_table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
