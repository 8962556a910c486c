"""A score report on disk: ``report.json`` (everything, with the protocol, the versions and the dataset's
recipe hash), ``episodes.csv`` (one row per episode, from which anyone can recompute the score) and
``report.md`` (the summary tables)."""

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
                "class_at_first_alarm", "credit", "false_alarms", "healthy_time_s")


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


def write_report(report: dict, out_dir: str | Path) -> dict[str, Path]:
    """Write ``report`` (from `ema_env.scoring.score`) into ``out_dir``; return the paths written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "report.json", "csv": out / "episodes.csv", "md": out / "report.md"}
    paths["json"].write_text(json.dumps(report, indent=2, sort_keys=True, default=float) + "\n")
    with paths["csv"].open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=_CSV_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(report["episodes_results"])
    lo, hi = report.get("score_ci95", (math.nan, math.nan))
    rows = [("score", f"{report['score']:.1f} (95 % CI {lo:.1f} to {hi:.1f})"),
            ("event recall", _fmt(report["event_recall"])),
            ("false alarms per hour of healthy operation", _fmt(report["false_alarms_per_hour"])),
            ("healthy episodes with an alarm", _fmt(report["healthy_episodes_with_alarm"])),
            ("delay median / p90 [s]", f"{_fmt(report['delay_median_s'])} / {_fmt(report['delay_p90_s'])}"),
            ("delay censored mean [s]", _fmt(report["delay_censored_mean_s"])),
            ("isolation accuracy at first alarm", _fmt(report["isolation_accuracy_at_first_alarm"]))]
    lines = [f"# {report['detector']} on {report['dataset']} ({report['split']})", "",
             f"Protocol {report['protocol']['name']} {report['protocol']['version']}, recipe hash "
             f"`{report['recipe_hash']}`, ema-env {report['ema_env_version']}; {report['episodes']} episodes "
             f"({report['faulty_episodes']} faulty).", "", "| metric | value |", "|---|---|"]
    lines += [f"| {name} | {value} |" for name, value in rows]
    lines += ["", "Confusion at first alarm (rows: true class; columns: class at first alarm, healthy = missed):",
              "", "| | " + " | ".join(FAULT_CLASSES) + " |", "|---|" + "---|" * len(FAULT_CLASSES)]
    lines += [f"| {FAULT_CLASSES[k]} | " + " | ".join(str(v) for v in row) + " |"
              for k, row in enumerate(report["confusion_at_first_alarm"]) if k > 0]
    paths["md"].write_text("\n".join(lines) + "\n")
    return paths
