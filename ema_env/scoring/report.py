"""A score report on disk: ``report.json`` (everything, with the protocol, the versions and the dataset's
recipe and manifest hashes), ``episodes.csv`` (one row per episode, from which anyone can recompute the
score), ``report.md`` (the summary tables) and, with matplotlib (the ``plot`` extra), its figures: the
confusion matrix, the delay distribution and the credit against detectability (`ema_env.scoring.plots`)."""

from __future__ import annotations

import csv
import importlib
import json
import math
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from ema_env.faults import FAULT_CLASSES

__all__ = ["write_report", "resolve_detector", "ENTRY_POINT_GROUP"]

#: The entry-point group through which detectors register their short names.
ENTRY_POINT_GROUP = "ema_env.detectors"

_CSV_COLUMNS = ("episode_id", "true_class", "onset_s", "detectable_from_s", "first_alarm_s", "delay_s",
                "delay_from_detectable_s", "class_at_first_alarm", "class_at_latest", "credit", "false_alarms",
                "healthy_time_s", "fault_samples", "fault_alarm_samples", "healthy_samples", "healthy_alarm_samples",
                "true_class_probability", "cost_sum", "cost_samples", "severity", "ambient_temperature_degc")

_FIGURES = (("confusion", "Confusion matrix at first alarm"), ("delays", "Detection delays"),
            ("score_vs_detectability", "Credit against the time the fault took to become detectable"))


def resolve_detector(spec: str) -> Any:
    """The detector class named ``spec``: a short name registered in the `ENTRY_POINT_GROUP` entry points,
    or ``module:Class``. ValueError naming the registered names otherwise."""
    if ":" in spec:
        module, _, attr = spec.partition(":")
        try:
            return getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as e:
            raise ValueError(f"detector {spec!r}: cannot import {attr!r} from {module!r} ({e})") from None
    found = {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}
    if spec not in found:
        raise ValueError(f"unknown detector {spec!r}; registered: {', '.join(sorted(found)) or 'none'} "
                         "(or give module:Class)")
    return found[spec].load()


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return "—" if math.isnan(value) else f"{value:.4g}"
    return str(value)


def _ci(report: dict, key: str, digits: int) -> str:
    lo, hi = report.get(f"{key}_ci95", (math.nan, math.nan))
    value = report[key]
    if isinstance(value, float) and math.isnan(value):
        return "—"
    return f"{value:.{digits}f}" + ("" if math.isnan(lo) else f" ({lo:.{digits}f} to {hi:.{digits}f})")


def _summary_rows(report: dict) -> list[tuple[str, str]]:
    return [
        ("score (95 % CI)", _ci(report, "score", 1)),
        ("event recall (95 % CI)", _ci(report, "event_recall", 3)),
        ("false alarms per hour of healthy operation", _fmt(report["false_alarms_per_hour"])),
        ("healthy episodes with an alarm", _fmt(report["healthy_episodes_with_alarm"])),
        ("delay from onset, median / p90 [s]", f"{_fmt(report['delay_median_s'])} / {_fmt(report['delay_p90_s'])}"),
        ("delay from detectable, median / p90 [s]", f"{_fmt(report['delay_from_detectable_median_s'])} / "
                                                    f"{_fmt(report['delay_from_detectable_p90_s'])}"),
        ("delay censored mean [s]", _fmt(report["delay_censored_mean_s"])),
        ("isolation accuracy at first alarm / at latest time", f"{_fmt(report['isolation_accuracy_at_first_alarm'])}"
                                                               f" / {_fmt(report['isolation_accuracy_at_latest'])}"),
        ("mean probability of the true class after onset", _fmt(report["true_class_probability_mean"])),
        ("samples: detection / missed / false-alarm rate", f"{_fmt(report['detection_rate'])} / "
                                                           f"{_fmt(report['missed_detection_rate'])} / "
                                                           f"{_fmt(report['false_alarm_rate'])}"),
        ("AUC-PR of the score (chance)", f"{_fmt(report['auc_pr'])} ({_fmt(report['auc_pr_chance'])})"),
        ("mean sample cost (= −mean FaultDetection-v0 reward)", _fmt(report["mean_sample_cost"])),
        ("compute time per sample [µs]", _fmt(1e6 * report["compute_time_per_sample_s"])),
    ]


def _bin_lines(report: dict) -> list[str]:
    lines = []
    for breakdown, bins in report.get("bins", {}).items():
        lines += ["", f"By {breakdown.replace('_', ' ')}:", "",
                  "| bin | episodes (faulty) | score (95 % CI) | event recall (95 % CI) | false alarms / h | "
                  "delay median [s] |", "|---|---|---|---|---|---|"]
        lines += [f"| {label} | {m['episodes']} ({m['faulty_episodes']}) | {_ci(m, 'score', 1)} | "
                  f"{_ci(m, 'event_recall', 2)} | {_fmt(m['false_alarms_per_hour'])} | {_fmt(m['delay_median_s'])} |"
                  for label, m in bins.items()]
    return lines


def write_report(report: dict, out_dir: str | Path, figures: bool = True) -> dict[str, Path]:
    """Write ``report`` (from `ema_env.scoring.score`) into ``out_dir``: report.json, episodes.csv, report.md
    and, with ``figures`` and matplotlib installed, the PNG figures it links; return the paths written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "report.json", "csv": out / "episodes.csv", "md": out / "report.md"}
    paths["json"].write_text(json.dumps(report, indent=2, sort_keys=True, default=float) + "\n")
    with paths["csv"].open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=_CSV_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(report["episodes_results"])
    if figures:
        try:
            from ema_env.scoring.plots import write_figures
            paths.update(write_figures(report, out))
        except ImportError:
            pass
    lines = [f"# {report['detector']} on {report['dataset']} ({report['split']})", "",
             f"Protocol {report['protocol']['name']} {report['protocol']['version']}, ema-env "
             f"{report['ema_env_version']}, recipe hash `{report['recipe_hash'][:12]}`, manifest SHA-256 "
             f"`{report.get('manifest_sha256', '')[:12]}`; {report['episodes']} episodes "
             f"({report['faulty_episodes']} faulty).", "", "| metric | value |", "|---|---|"]
    lines += [f"| {name} | {value} |" for name, value in _summary_rows(report)]
    lines += ["", "Confusion at first alarm (rows: true class; columns: class at first alarm, healthy = missed):",
              "", "| | " + " | ".join(FAULT_CLASSES) + " |", "|---|" + "---|" * len(FAULT_CLASSES)]
    lines += [f"| {FAULT_CLASSES[k]} | " + " | ".join(str(v) for v in row) + " |"
              for k, row in enumerate(report["confusion_at_first_alarm"]) if k > 0]
    lines += _bin_lines(report)
    for key, caption in _FIGURES:
        if key in paths:
            lines += ["", f"![{caption}]({paths[key].name})"]
    paths["md"].write_text("\n".join(lines) + "\n")
    return paths
