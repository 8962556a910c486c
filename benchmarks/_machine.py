"""What the benchmarks share: one thread for every numerical library, a record of the machine, and the
writing of their JSON results.

Import it before numpy or numba: it sets the thread counts they read when they load.
"""

from __future__ import annotations

import json
import math
import os
import platform
from pathlib import Path
from typing import Any, Callable

THREAD_VARIABLES = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                    "NUMEXPR_NUM_THREADS")
for _name in THREAD_VARIABLES:
    os.environ[_name] = "1"


def cpu_model() -> str:
    """The processor's model name from /proc/cpuinfo (or what `platform` knows)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine_info(versions: dict[str, str | None]) -> dict:
    """Platform, CPU, the given library versions, load and the thread settings of this run."""
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    return {
        "platform": platform.platform(), "machine": platform.machine(), "cpu_model": cpu_model(),
        "logical_cpus": os.cpu_count(), "load_average_1_5_15_min": load,
        "python": platform.python_version(), "versions": versions,
        "threads": {k: os.environ.get(k) for k in THREAD_VARIABLES[:3]},
    }


ROOT = Path(__file__).resolve().parents[1]


def relative(path: Path) -> str:
    """``path`` relative to the repository root when it lies below it, else as given."""
    try:
        return str(Path(path).resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def json_ready(value: Any) -> Any:
    """``value`` as plain JSON data: numpy scalars and arrays to Python, non-finite floats to None, tuples to
    lists, keys to strings."""
    import numpy as np  # here: this module is imported before numpy reads its thread counts

    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_result(result: dict, out: Path, render_table: Callable[[dict], str], also: Path | None = None) -> None:
    """Write a benchmark's result as JSON to ``out`` (made JSON-ready), print its table and what was written
    (and ``also``, a file the run wrote beside it)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(json_ready(result), indent=2) + "\n")
    print()
    print(render_table(result))
    written = f"{out} and {also}" if also is not None else f"{out}"
    print(f"\nwrote {written} in {result['meta']['total_runtime_s']:.0f} s")
