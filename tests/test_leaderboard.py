"""The leaderboard: its discrimination checks on known rows, the refusal of a competitor that reads labels,
and `ema-env quickstart` end to end on ema-fdi-mini."""

import json
import math
import subprocess
import sys

import pytest

from ema_env.scoring import leaderboard
from ema_env.scoring.leaderboard import discrimination_checks


def _row(detector, split, score, sanity=False, jam_delay=math.nan):
    return {"detector": detector, "split": split, "score": score, "sanity": sanity,
            "full_jam_delay_median_s": jam_delay + 0.2, "full_jam_delay_from_detectable_median_s": jam_delay}


def _rows(residual_shift=40.0, cusum_test=60.0, best_jam_delay=0.02):
    rows = []
    for split in ("test", "test_shift"):
        rows += [_row("never", split, 0.0, True), _row("always", split, -300.0, True),
                 _row("random", split, -20.0, True), _row("oracle", split, 100.0, True)]
    rows += [_row("residual", "test", 70.0, jam_delay=best_jam_delay), _row("residual", "test_shift", residual_shift),
             _row("cusum", "test", cusum_test, jam_delay=0.5), _row("cusum", "test_shift", 30.0)]
    return rows


def test_checks_pass_on_a_discriminating_board_and_fail_where_they_should():
    checks = discrimination_checks(_rows())
    assert set(checks) == {"oracle_bound", "never_bound", "always_bound", "random_bound",
                           "best_detects_full_jams_fast", "none_perfect", "scores_drop_on_shift"}
    assert all(c["passed"] for c in checks.values()), checks
    assert checks["best_detects_full_jams_fast"]["seen"]["detector"] == "residual"
    assert not discrimination_checks(_rows(residual_shift=75.0))["scores_drop_on_shift"]["passed"]
    assert not discrimination_checks(_rows(cusum_test=99.9))["none_perfect"]["passed"]
    assert not discrimination_checks(_rows(best_jam_delay=0.3))["best_detects_full_jams_fast"]["passed"]
    rows = _rows()
    rows[2]["score"] = 5.0                                               # random above 0 on test
    assert not discrimination_checks(rows)["random_bound"]["passed"]


def test_a_competitor_that_reads_labels_is_refused(mini_dataset, monkeypatch):
    from detectors.sanity import Oracle

    class Cheat(Oracle):
        name = "cheat"
        sanity = False

    monkeypatch.setattr(leaderboard, "resolve_detector", lambda spec: Cheat)
    with pytest.raises(ValueError, match="'cheat' reads the labels"):
        leaderboard.run_leaderboard(mini_dataset[1], ["cheat"], progress=None)


def test_quickstart_generates_fits_scores_and_reports(tmp_path):
    pytest.importorskip("pyarrow")
    pytest.importorskip("matplotlib")
    pytest.importorskip("sklearn")
    out = tmp_path / "qs"
    done = subprocess.run([sys.executable, "-m", "ema_env", "quickstart", "--out", str(out), "--workers", "1"],
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    assert f"wrote {out / 'report.md'}" in done.stdout
    board = json.loads((out / "leaderboard.json").read_text())
    names = {r["detector"] for r in board["rows"]}
    assert names == set(leaderboard.BASELINES)
    assert {r["split"] for r in board["rows"]} == {"test", "test_shift"}
    by = {(r["detector"], r["split"]): r for r in board["rows"]}
    assert by[("oracle", "test")]["score"] == pytest.approx(100.0) and by[("never", "test")]["score"] == 0.0
    assert by[("always", "test")]["score"] < 0.0
    md = (out / "report.md").read_text()
    assert "![Scores](leaderboard.png)" in md and (out / "leaderboard.png").stat().st_size > 10_000
    for name in leaderboard.BASELINES:
        assert (out / "reports" / name / "test" / "report.md").is_file()


def test_the_markdown_renders_a_board_read_back_from_json():
    rows = _rows()
    for r in rows:
        r.update(score_ci95=[r["score"] - 1.0, r["score"] + 1.0], event_recall=0.5, false_alarms_per_hour=None,
                 delay_median_s=None, isolation_accuracy_at_first_alarm=0.9, auc_pr=0.7,
                 compute_time_per_sample_s=2e-6)
        if r["detector"] == "never":
            r["full_jam_delay_median_s"] = r["full_jam_delay_from_detectable_median_s"] = None
    board = {"dataset": "d", "recipe_hash": "a" * 64, "manifest_sha256": "b" * 64, "protocol": "standard",
             "protocol_version": "1.0", "ema_env_version": "0", "splits": ["test", "test_shift"], "rows": rows,
             "checks": discrimination_checks(rows)}
    md = leaderboard.leaderboard_markdown(json.loads(json.dumps(board)))
    assert md.index("**residual**") < md.index("**cusum**") < md.index("*oracle*")     # competitors by score first
    assert "| *never* | 0.0 (-1.0 to 1.0) | 0.50 | — | — | — / — |" in md and "✓ `scores_drop_on_shift`" in md
