"""Smoke test of ``benchmarks/dataset_speed.py --quick``: it generates at 1 and 2 workers, times the
`simulate_batch` reference, and its JSON, profile and tables have what they claim.

No timing thresholds: only that every rate is a positive number and every target has a verdict. Takes
about 10 s once the engine is compiled and cached (a cold numba cache adds its compilation).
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
SCRIPT = ROOT / "benchmarks" / "dataset_speed.py"
KINDS = {"episodes", "samples", "true", "twins", "other"}


def _positive(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path, str]:
    tmp = tmp_path_factory.mktemp("dataset_speed")
    out = tmp / "dataset_speed.json"
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--out", str(out), "--work-dir", str(tmp / "work")],
                          cwd=ROOT, capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads(out.read_text()), out, proc.stdout


@pytest.fixture(scope="module")
def script() -> ModuleType:
    """The script as a module; its import sets the benchmarks' thread variables, undone here."""
    return import_script(SCRIPT, "dataset_speed_script")


def test_meta_records_machine_recipe_and_definitions(quick_run: tuple[dict, Path, str]) -> None:
    meta = quick_run[0]["meta"]
    assert meta["quick"] is True
    for key in ("date", "platform", "cpu_model", "python", "sources_hash_start"):
        assert isinstance(meta[key], str) and meta[key], key
    assert {"ema_env", "numpy", "numba", "pyarrow"} <= set(meta["versions"])
    assert meta["threads"]["NUMBA_NUM_THREADS"] == "1"
    assert meta["workers"] == [1, 2] and meta["cores"] >= 1
    assert meta["recipe"]["name"] == "ema-fdi-v0" and _positive(meta["recipe"]["duration_s"])
    assert {"simulated_s", "per_core", "ratio_per_core_to_simulate_batch", "linearity"} <= set(meta["definitions"])
    assert _positive(meta["total_runtime_s"])


def test_reference_and_generation_rates_are_positive(quick_run: tuple[dict, Path, str]) -> None:
    result = quick_run[0]
    ref = result["reference"]
    assert _positive(ref["simulated_s_per_wall_s"]) and ref["n_diverged"] == 0
    assert ref["scenarios"] == result["meta"]["recipe"]["shard_episodes"]
    cases = result["cases"]
    assert {(c["episodes_per_split"], c["workers"]) for c in cases} == {(1, 1), (2, 1), (1, 2), (2, 2)}
    duration = result["meta"]["recipe"]["duration_s"]
    for c in cases:
        best = c["best"]
        assert best["episodes"] == 4 * c["episodes_per_split"]
        assert math.isclose(best["simulated_s"], (best["episodes"] + best["faulty_episodes"]) * duration)
        for key in ("simulated_s_per_wall_s", "simulated_s_per_wall_s_per_core", "episodes_per_s",
                    "ratio_per_core_to_simulate_batch", "ratio_cpu_time_to_simulate_batch", "bytes_per_episode_s",
                    "peak_rss_bytes", "total_peak_sampled_bytes"):
            assert _positive(c[key]), (key, c[key])
        assert math.isclose(c["simulated_s_per_wall_s_per_core"] * c["cores_counted"], c["simulated_s_per_wall_s"])
        assert math.isclose(c["ratio_per_core_to_simulate_batch"],
                            c["simulated_s_per_wall_s_per_core"] / ref["simulated_s_per_wall_s"])
        assert _positive(c["ratio_per_core_to_simulate_batch_same_processes"])
        own = c["ratio_per_core_to_simulate_batch_same_processes"]
        assert own >= c["ratio_per_core_to_simulate_batch"] * (1 - 1e-9), "the run's best reference is the fastest"
        assert isinstance(c["target_met"], bool)
        assert set(best["manifest_bytes_by_kind"]) == KINDS
        assert best["manifest_bytes"] == sum(best["manifest_bytes_by_kind"].values()) > 0
        assert best["directory_bytes"] >= best["manifest_bytes"]
    with_twins = [c for c in cases if c["episodes_per_split"] == 2]
    assert all(c["best"]["faulty_episodes"] > 0 for c in with_twins), "twins are counted"
    assert result["disk"]["same_bytes_at_every_worker_count"] is True


def test_targets_have_verdicts(quick_run: tuple[dict, Path, str]) -> None:
    result = quick_run[0]
    targets = result["targets"]
    assert set(targets) == {"ratio_per_core", "linearity", "peak_rss"}
    assert targets["ratio_per_core"]["threshold"] == 0.6
    for section in ("ratio_per_core", "linearity"):
        assert set(targets[section]["per_workers"]) == {"1", "2"}
        for verdict in targets[section]["per_workers"].values():
            assert _positive(verdict["value"]) and isinstance(verdict["met"], bool)
    for lin in result["linearity"].values():
        assert lin["episodes"] == [4, 8] and _positive(lin["ratio"])
    peak = targets["peak_rss"]
    for key in ("value_bytes", "all_processes_bytes", "main_process_full_recipe_extrapolated_bytes",
                "all_processes_full_recipe_bound_bytes", "ru_maxrss_larger_bytes"):
        assert _positive(peak[key]), key
    for key in ("met", "all_processes_met", "all_processes_full_recipe_bound_met"):
        assert isinstance(peak[key], bool), key
    assert peak["all_processes_bytes"] >= peak["value_bytes"]


def test_profile_splits_one_shard(quick_run: tuple[dict, Path, str]) -> None:
    result, out, _ = quick_run
    prof = result["profile"]
    assert _positive(prof["total_s"]) and _positive(prof["unprofiled_wall_s"])
    assert set(prof["parts_s"]) == set(prof["parts"])
    assert all(v >= 0.0 for v in prof["parts_s"].values())
    assert prof["parts_s"]["plant_rk4"] > 0 and prof["parts_s"]["parquet"] > 0 and prof["parts_s"]["checksums"] > 0
    assert sum(prof["parts_s"].values()) <= prof["total_s"] * (1 + 1e-9)
    text = (out.parent / "dataset_speed_profile.txt").read_text()
    assert "cumulative" in text and "generate" in text


def test_table_renders(quick_run: tuple[dict, Path, str], script: ModuleType) -> None:
    result, _, stdout = quick_run
    table = script.render_table(result)
    assert "| Run | Episodes (twins) |" in table and "| Target | Measured | Threshold | Met |" in table
    assert "`simulate_batch`" in table and "Bytes on disk per stored simulated second" in table
    assert table in stdout


def test_readme_sections_are_registered() -> None:
    module = import_script(SCRIPT.parent / "update_readme.py", "update_readme_script")
    assert "dataset_speed" in module.SECTIONS
    for readme in module.READMES:
        text = readme.read_text()
        assert "<!-- dataset_speed:start -->" in text and "<!-- dataset_speed:end -->" in text, readme
