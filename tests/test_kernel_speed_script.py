"""Smoke test of ``benchmarks/kernel_speed.py --quick``: it runs and writes a complete JSON.

No timing thresholds: speed is judged by running the benchmark, not by tests on noisy machines. Takes
about 10 s once the kernel is compiled and cached (the rest of the suite compiles it; a cold numba cache
adds the compilation, up to a minute or two on a slow machine).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "kernel_speed.py"


def _positive(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, str]:
    out = tmp_path_factory.mktemp("kernel_speed") / "kernel_speed.json"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--out", str(out)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads(out.read_text()), proc.stdout


def test_meta_records_machine_and_step(quick_run: tuple[dict, str]) -> None:
    result, _ = quick_run
    meta = result["meta"]
    assert meta["quick"] is True
    assert _positive(meta["dt_s"]) and _positive(meta["repeats"]) and _positive(meta["total_runtime_s"])
    for key in ("date", "platform", "cpu_model", "python", "sources_hash"):
        assert isinstance(meta[key], str) and meta[key], key
    for key in ("numba", "numpy", "scipy", "ema_env"):
        assert isinstance(meta["versions"][key], str) and meta["versions"][key], key
    assert meta["threads"]["NUMBA_NUM_THREADS"] == "1"


def test_single_scenario_and_batch_rates_are_positive(quick_run: tuple[dict, str]) -> None:
    result, _ = quick_run
    single = result["single_scenario"]
    assert set(single["paths"]) == {"kernel_no_output_10ms", "kernel_no_output_1ms", "simulate_1khz"}
    for path in single["paths"].values():
        for key in ("wall_s", "cpu_s", "steps", "steps_per_s", "simulated_s_per_wall_s"):
            assert _positive(path[key]), key
        assert isinstance(path["target_met"], bool)
    batch = result["batch"]
    assert batch["n_scenarios"] > 1
    assert set(batch["paths"]) == {"kernel_no_output_10ms", "kernel_no_output_1ms", "simulate_batch_1khz"}
    for path in batch["paths"].values():
        for key in ("wall_s", "scenario_steps", "scenario_steps_per_s"):
            assert _positive(path[key]), key
        assert path["n_diverged"] == 0
        assert isinstance(path["target_met"], bool)


def test_pure_python_loop_ran_interpreted(quick_run: tuple[dict, str]) -> None:
    result, _ = quick_run
    py = result["python_loop"]
    assert py["python"]["jit_disabled"] is True
    assert py["kernel_same_window"]["jit_disabled"] is False
    assert py["same_result"] is True
    for value in (py["python"]["steps_per_s"], py["kernel_same_window"]["steps_per_s"], py["speedup_same_window"],
                  py["speedup_vs_single_scenario_run"]):
        assert _positive(value)


def test_solve_ivp_comparison_is_complete(quick_run: tuple[dict, str]) -> None:
    result, _ = quick_run
    ivp = result["solve_ivp"]
    assert _positive(ivp["kernel"]["wall_s"]) and _positive(ivp["kernel"]["max_error_x_surface_m"])
    assert _positive(ivp["kernel_integration_only"]["wall_s"])
    assert _positive(ivp["reference"]["wall_s"])
    assert set(ivp["lsoda"]) == {"interval_by_interval", "segments_between_input_changes", "whole_horizon"}
    for variant in ivp["lsoda"].values():
        assert _positive(variant["wall_s"]) and _positive(variant["rtol"]) and _positive(variant["ratio_to_kernel"])
        assert variant["sweep"], "the tolerance sweep was recorded"
        if variant["equal_accuracy"]:
            assert variant["max_error_x_surface_m"] <= ivp["kernel"]["max_error_x_surface_m"]
    assert ivp["fastest_lsoda"] in ivp["lsoda"]
    assert _positive(ivp["ratio"])
    assert isinstance(ivp["target_met"], bool)


def test_targets_and_table(quick_run: tuple[dict, str]) -> None:
    result, stdout = quick_run
    targets = result["targets"]
    assert set(targets) == {"single_scenario_simulated_s_per_wall_s", "batch_scenario_steps_per_s",
                            "solve_ivp_ratio"}
    for target in targets.values():
        assert _positive(target["target"])
    assert isinstance(targets["solve_ivp_ratio"]["met"], bool)
    assert "| Measurement | Result | Target | Met | CPU share |" in stdout
    assert stdout.count("\n| ") >= 10
