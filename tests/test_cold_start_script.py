"""Smoke test of ``benchmarks/cold_start.py --quick``: it runs ``simulate_functional`` cold and warm, and its
JSON and table have what they claim.

No timing thresholds beyond the obvious (a warm run, which loads the compiled code, takes less CPU than a
cold one, which compiles it). Takes about 20 s: the cold run compiles the functional level's kernel into
an empty cache directory, whatever the suite's own cache holds.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest
from conftest import import_script

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "cold_start.py"


def _positive(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, str]:
    out = tmp_path_factory.mktemp("cold_start") / "x.json"
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--out", str(out)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads(out.read_text()), proc.stdout


@pytest.fixture(scope="module")
def script() -> ModuleType:
    """The script as a module; its import sets the benchmarks' thread variables, undone here."""
    return import_script(SCRIPT, "cold_start_script")


def test_quick_run_measures_simulate_functional_cold_and_warm(quick_run: tuple[dict, str]) -> None:
    result, _ = quick_run
    meta = result["meta"]
    assert meta["quick"] is True
    for key in ("date", "platform", "cpu_model", "python"):
        assert isinstance(meta[key], str) and meta[key], key
    assert isinstance(meta["versions"]["numba"], str)
    (stage,) = result["stages"]
    assert stage["name"] == "simulate_functional"
    cold, warm = stage["cold"], stage["warm"]
    for run in (cold, warm):
        assert run["returncode"] == 0
        assert _positive(run["wall_s"]) and _positive(run["cpu_s"])
    assert cold["sources_hash"] == warm["sources_hash"]
    assert cold["cache_dir"] == warm["cache_dir"]
    assert warm["cpu_s"] < cold["cpu_s"]
    assert cold["cache_files_after"] > 0


def test_compile_breakdown_names_the_package_functions(quick_run: tuple[dict, str]) -> None:
    cold, warm = quick_run[0]["stages"][0]["cold"], quick_run[0]["stages"][0]["warm"]
    compiles = cold["compiles"]
    assert compiles, "the cold run compiled something"
    assert any(c["function"].startswith("ema_env.") for c in compiles)
    for c in compiles:
        assert c["signatures"] >= 1 and c["seconds"] >= 0.0
    assert _positive(cold["compile_s"]) and cold["compile_s"] <= cold["wall_s"]
    assert not any(c["function"].startswith("ema_env.") for c in warm["compiles"]), "the warm run loaded its code"


def test_targets_and_table(quick_run: tuple[dict, str], script: ModuleType) -> None:
    result, stdout = quick_run
    stage = result["stages"][0]
    assert set(stage["targets"]) == {"cold_cpu_s", "warm_wall_s"}
    for target in stage["targets"].values():
        assert _positive(target["limit"]) and isinstance(target["met"], bool)
    assert isinstance(stage["met"], bool)
    table = script.render_table(result)
    assert "| Stage | Cold wall | Cold CPU | Warm wall | Target | Met |" in table
    assert "`simulate_functional`" in table
    assert table in stdout
