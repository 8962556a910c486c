"""The detector leaderboard of a dataset: every detector fitted on train (thresholds from val), scored on
``test`` and ``test_shift`` separately (never pooled), with the sanity rows, confidence intervals, the
checks that the benchmark discriminates, a Markdown table and figures.

Detectors are named by their entry points (`ema_env.scoring.report.ENTRY_POINT_GROUP`) or ``module:Class``,
so that `ema_env` never imports `detectors`. A detector that reads labels (``uses_labels``) is refused
unless it is a sanity row (the oracle): it bounds the scores and never competes.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

import ema_env
import ema_env.data
from ema_env.data.dataset import FaultDataset
from ema_env.faults import FAULT_CLASSES

from .protocol import PROFILES
from .report import resolve_detector, write_report
from .run import fit_detector, score

__all__ = ["BASELINES", "SCORED_SPLITS", "run_leaderboard", "leaderboard_markdown", "discrimination_checks",
           "write_leaderboard_figures"]

#: The baselines of the leaderboard, sanity rows first (their entry-point names).
BASELINES = ("never", "always", "random", "oracle", "residual-raw", "residual", "cusum", "features")
#: The splits a leaderboard scores, each on its own.
SCORED_SPLITS = ("test", "test_shift")


def _full_jams(report: dict, dataset: Any) -> dict[str, float]:
    """Recall and median delays (from the onset and from ``detectable_from_s``) over the split's full jams
    (`ema_env.faults.jam_envelope`'s ``full`` kind)."""
    table = dataset.episodes
    kinds = dict(zip(table.column("episode_id").to_pylist(), table.column("jam_kind").to_pylist(), strict=True))
    latest = report["protocol"]["latest_s"]
    full = [r for r in report["episodes_results"] if kinds.get(r["episode_id"]) == "full"]
    found = [r for r in full if math.isfinite(r["delay_s"]) and r["delay_s"] <= latest]
    from_detectable = [r["delay_from_detectable_s"] for r in found if math.isfinite(r["delay_from_detectable_s"])]
    return {"full_jams": len(full), "full_jam_recall": len(found) / len(full) if full else math.nan,
            "full_jam_delay_median_s": float(np.median([r["delay_s"] for r in found])) if found else math.nan,
            "full_jam_delay_from_detectable_median_s": float(np.median(from_detectable)) if from_detectable
            else math.nan}


def _row(name: str, detector: Any, report: dict, dataset: Any, fit_s: float) -> dict:
    classes = report["bins"]["fault_class"]
    return {
        "detector": name, "split": report["split"], "sanity": report["sanity"], "score": report["score"],
        "score_ci95": report.get("score_ci95", [math.nan, math.nan]), "event_recall": report["event_recall"],
        "false_alarms_per_hour": report["false_alarms_per_hour"], "delay_median_s": report["delay_median_s"],
        "delay_p90_s": report["delay_p90_s"], "delay_censored_mean_s": report["delay_censored_mean_s"],
        "isolation_accuracy_at_first_alarm": report["isolation_accuracy_at_first_alarm"],
        "detection_rate": report["detection_rate"], "false_alarm_rate": report["false_alarm_rate"],
        "auc_pr": report["auc_pr"], "compute_time_per_sample_s": report["compute_time_per_sample_s"],
        "fit_time_s": fit_s, "params": _jsonable(getattr(detector, "get_params", dict)()),
        "recall_by_class": {c: classes[c]["event_recall"] for c in FAULT_CLASSES[1:] if c in classes},
        **_full_jams(report, dataset),
    }


def _jsonable(params: dict) -> dict:
    return {k: (v if isinstance(v, (int, float, str, bool, type(None))) else repr(v)) for k, v in params.items()}


def run_leaderboard(root: str | Path, detectors: Sequence[str] = BASELINES, splits: Sequence[str] = SCORED_SPLITS,
                    protocol: str = "standard", reports_dir: str | Path | None = None, bootstrap: int = 1000,
                    progress: Any = print) -> dict:
    """Fit every detector of ``detectors`` on the dataset in ``root`` and score it on each of ``splits``;
    with ``reports_dir``, each report is written to ``reports_dir/<detector>/<split>/``. Returns the
    leaderboard: the dataset's name and hashes, the protocol, the rows (one per detector and split) and
    the `discrimination_checks`."""
    if protocol not in PROFILES:
        raise ValueError(f"protocol must be one of {sorted(PROFILES)}, got {protocol!r}")
    first = ema_env.data.load(root, split=splits[0])                  # checks every file of the dataset
    datasets = {split: FaultDataset(first.root, split, first.manifest) for split in splits}
    rows = []
    for spec in detectors:
        detector = resolve_detector(spec)()
        name = getattr(detector, "name", spec)
        if getattr(detector, "uses_labels", False) and not getattr(detector, "sanity", False):
            raise ValueError(f"detector {name!r} reads the labels: only a sanity row may, never a competitor")
        start = time.perf_counter()
        fit_detector(detector, root, verify=False)
        fit_s = time.perf_counter() - start
        for split, dataset in datasets.items():
            report = score(detector, dataset, protocol=protocol, bootstrap=bootstrap)
            if reports_dir is not None:
                write_report(report, Path(reports_dir) / name / split)
            rows.append(_row(name, detector, report, dataset, fit_s))
            if progress:
                lo, hi = rows[-1]["score_ci95"]
                progress(f"{name:>14} {split:>10}: score {report['score']:8.1f} ({lo:.1f} to {hi:.1f}), "
                         f"recall {report['event_recall']:.2f}, {report['false_alarms_per_hour']:.3g} false alarms/h")
    manifest = next(iter(datasets.values())).manifest
    board = {"dataset": manifest["name"], "recipe_hash": manifest["recipe_hash"],
             "manifest_sha256": next(iter(datasets.values())).manifest_sha256, "protocol": protocol,
             "protocol_version": PROFILES[protocol].version, "ema_env_version": ema_env.__version__,
             "splits": list(splits), "rows": rows}
    board["checks"] = discrimination_checks(rows)
    return board


def discrimination_checks(rows: Sequence[dict], fast_jam_s: float = 0.1) -> dict[str, dict]:
    """Whether the leaderboard discriminates: oracle 100 and never 0, always and random at most 0, the best
    competitor detects full jams within ``fast_jam_s`` [s] (median, from the time each jam became
    detectable: a full jam at standstill has no signature until the command moves again), no competitor is
    perfect, and every competitor scores lower on ``test_shift`` than on ``test``. Each check: ``passed``
    and what was seen."""
    by = {(r["detector"], r["split"]): r for r in rows}
    splits = sorted({r["split"] for r in rows})
    competitors = sorted({r["detector"] for r in rows if not r["sanity"]})
    checks: dict[str, dict] = {}

    def check(key: str, passed: bool, seen: Any) -> None:
        checks[key] = {"passed": bool(passed), "seen": seen}

    for name, ok in (("oracle", lambda s: abs(s - 100.0) < 1e-9), ("never", lambda s: s == 0.0),
                     ("always", lambda s: s <= 0.0), ("random", lambda s: s <= 0.0)):
        seen = {s: by[(name, s)]["score"] for s in splits if (name, s) in by}
        if seen:
            check(f"{name}_bound", all(ok(v) for v in seen.values()), seen)
    if competitors and "test" in splits:
        best = max(competitors, key=lambda d: by[(d, "test")]["score"])
        delay = by[(best, "test")]["full_jam_delay_from_detectable_median_s"]
        check("best_detects_full_jams_fast", math.isfinite(delay) and delay <= fast_jam_s,
              {"detector": best, "full_jam_delay_from_detectable_median_s": delay,
               "full_jam_delay_median_s": by[(best, "test")]["full_jam_delay_median_s"], "bound_s": fast_jam_s})
        check("none_perfect", all(by[(d, s)]["score"] < 99.5 for d in competitors for s in splits if (d, s) in by),
              {d: by[(d, "test")]["score"] for d in competitors})
        if "test_shift" in splits:
            check("scores_drop_on_shift", all(by[(d, "test_shift")]["score"] < by[(d, "test")]["score"]
                                              for d in competitors),
                  {d: [by[(d, "test")]["score"], by[(d, "test_shift")]["score"]] for d in competitors})
    return checks


def _f(value: Any, digits: int = 2, scale: float = 1.0) -> str:
    """``value × scale`` with ``digits`` decimals; "—" for a missing value (NaN, or None as read from JSON)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value * scale:.{digits}f}" if isinstance(value, (int, float)) else str(value)


def _rounded(value: Any) -> Any:
    """``value`` with its floats to 4 significant digits (for the checks' text)."""
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_rounded(v) for v in value]
    return float(f"{value:.4g}") if isinstance(value, float) and math.isfinite(value) else value


def leaderboard_markdown(board: dict) -> str:
    """The leaderboard as Markdown: one table per split, competitors by score then the sanity rows, and
    the discrimination checks."""
    lines = [f"Dataset `{board['dataset']}` (recipe `{board['recipe_hash'][:12]}`, manifest "
             f"`{board['manifest_sha256'][:12]}`), protocol {board['protocol']} {board['protocol_version']}, "
             f"ema-env {board['ema_env_version']}. Fitted on train (thresholds from val); each split scored on its "
             "own. Sanity rows in italics.", ""]
    for split in board["splits"]:
        rows = [r for r in board["rows"] if r["split"] == split]
        rows.sort(key=lambda r: (r["sanity"], -r["score"]))
        lines += [f"**{split}**", "",
                  "| detector | score (95 % CI) | event recall | false alarms / h | delay median [s] | "
                  "full-jam delay median from onset / detectable [ms] | isolation at first alarm | AUC-PR | "
                  "µs / sample |", "|---|---|---|---|---|---|---|---|---|"]
        for r in rows:
            name = f"*{r['detector']}*" if r["sanity"] else f"**{r['detector']}**"
            lo, hi = r["score_ci95"]
            lines.append(f"| {name} | {_f(r['score'], 1)} ({_f(lo, 1)} to {_f(hi, 1)}) | {_f(r['event_recall'])} | "
                         f"{_f(r['false_alarms_per_hour'], 1)} | {_f(r['delay_median_s'], 3)} | "
                         f"{_f(r['full_jam_delay_median_s'], 0, 1e3)} / "
                         f"{_f(r['full_jam_delay_from_detectable_median_s'], 0, 1e3)} | "
                         f"{_f(r['isolation_accuracy_at_first_alarm'])} | {_f(r['auc_pr'])} | "
                         f"{_f(r['compute_time_per_sample_s'], 2, 1e6)} |")
        lines.append("")
    lines += ["Checks that the benchmark discriminates:", ""]
    lines += [f"- {'✓' if c['passed'] else '✗'} `{key}`: {_rounded(c['seen'])}" for key, c in board["checks"].items()]
    return "\n".join(lines) + "\n"


def write_leaderboard_figures(board: dict, out_dir: str | Path, prefix: str = "") -> dict[str, Path]:
    """The leaderboard's figures (`ema_env.scoring.plots`): the scores per detector and split, and the event
    recall per fault class. Needs matplotlib (the ``plot`` extra)."""
    from .plots import plot_class_recall, plot_leaderboard

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    title = f"{board['dataset']}, protocol {board['protocol']} {board['protocol_version']}"
    return {"scores": plot_leaderboard(board["rows"], out / f"{prefix}leaderboard.png", title=f"Scores on {title}"),
            "recall": plot_class_recall([r for r in board["rows"] if not r["sanity"]],
                                        out / f"{prefix}class_recall.png", title=f"Event recall on {title}")}
