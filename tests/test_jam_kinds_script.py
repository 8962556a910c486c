"""Smoke test of ``benchmarks/jam_kinds.py``: ``--quick`` runs, its JSON has what the tables quote, and what
it measures agrees with the partial and full jam definitions."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "jam_kinds.py"


def test_quick_run(tmp_path: Path) -> None:
    out = tmp_path / "jam_kinds.json"
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--out", str(out)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    result = json.loads(out.read_text())
    assert set(result) == {"meta", "ranges", "sweep", "hits"} and result["meta"]["quick"] is True
    r = result["ranges"]
    assert r["kinds"]["partial"] + r["kinds"]["full"] == r["episodes"]
    assert r["partial_force_n"]["p100"] < r["partial_max_force_n"]["p100"]
    assert r["full_force_n"]["p0"] >= 1.1 * r["lock_force_n"]["p0"]
    s = result["sweep"]
    assert s["partial"]["longest_stuck_against_error_s"] <= 5e-3
    assert s["full"]["never_locked"] == 0 and s["full"]["largest_travel_after_lock_m"] < 1e-4
    assert result["hits"] and all(h["locked"] and h["travel_after_lock_m"] < 1e-4 for h in result["hits"])
    table = subprocess.run([sys.executable, str(SCRIPT), "--table", str(out)], cwd=ROOT, capture_output=True,
                           text=True, timeout=120)
    assert table.returncode == 0 and "Full jams stepped onto the moving actuator" in table.stdout
