"""The figures of a score report and of the leaderboard, as PNG files sized for a README.

`write_figures` draws three figures of one report (`ema_env.scoring.score`): the confusion matrix at the first
alarm, the distribution of the detection delays per fault class, and the credit of each faulty episode against
how late its fault became detectable. `plot_leaderboard` and `plot_class_recall` draw the scores and the
per-class recalls of several detectors, the ``test`` and ``test_shift`` splits side by side, never pooled.

matplotlib (the ``plot`` extra) is imported only when a figure is drawn; the figures are `matplotlib.figure.Figure`
objects on an Agg canvas, so that no pyplot state or interactive backend is touched.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ema_env.faults import FAULT_CLASSES

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["write_figures", "plot_leaderboard", "plot_class_recall"]

#: Size [in] and resolution [dpi] of the figures.
FIGSIZE = (6.4, 4.0)
DPI = 120
#: Delays are drawn on a log axis; a delay below this [s] (an alarm at the onset sample) is drawn at it.
DELAY_FLOOR_S = 1e-3
#: The leaderboard's score axis stops here; a score below it is drawn to it and annotated with its value.
SCORE_AXIS_MIN = -100.0
#: Splits in the order they are drawn; any other split follows, in order of appearance.
SPLIT_ORDER = ("test", "test_shift")


def _figure(figsize: tuple[float, float] = FIGSIZE) -> Figure:
    """A Figure on its own Agg canvas; ImportError naming the extra when matplotlib is missing."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as e:
        raise ImportError('the figures need matplotlib: pip install "ema-env[plot]"') from e
    fig = Figure(figsize=figsize, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fig.savefig(path, dpi=DPI)
    finally:
        fig.clear()
    return path


def _num(value: Any) -> float:
    """``value`` as a float, NaN for None or anything not a number (a report read back from JSON)."""
    try:
        return math.nan if value is None else float(value)
    except (TypeError, ValueError):
        return math.nan


def _note(ax: Axes, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=10, color="0.35")


def _class_names(n: int) -> list[str]:
    return [FAULT_CLASSES[k] if k < len(FAULT_CLASSES) else f"class {k}" for k in range(n)]


def _class_colours(n: int) -> list[str]:
    return [f"C{k % 10}" for k in range(n)]


def _subtitle(report: dict) -> str:
    protocol = report.get("protocol") or {}
    return (f"{report.get('detector', '?')} on {report.get('dataset', '?')} ({report.get('split', '?')}), "
            f"protocol {protocol.get('name', '?')} {protocol.get('version', '?')}")


def _faulty(report: dict) -> list[dict]:
    return [r for r in report.get("episodes_results", []) if int(r.get("true_class", 0)) > 0]


def _confusion_figure(report: dict) -> Figure:
    """Confusion matrix at the first alarm: rows the true fault classes, columns the class reported at the
    first alarm, the first column ``missed`` (no alarm within the latest useful time). Cells show counts of
    episodes, coloured by their fraction of the row."""
    matrix = np.asarray(report.get("confusion_at_first_alarm") or [], dtype=float)
    n = matrix.shape[0] if matrix.ndim == 2 and matrix.shape[0] == matrix.shape[1] else len(FAULT_CLASSES)
    if matrix.shape != (n, n):
        matrix = np.zeros((n, n))
    names = _class_names(n)
    counts = matrix[1:]
    fig = _figure()
    ax = fig.add_subplot()
    ax.set_title(f"Confusion at first alarm\n{_subtitle(report)}", fontsize=9)
    totals = counts.sum(axis=1, keepdims=True)
    fractions = np.divide(counts, totals, out=np.zeros_like(counts), where=totals > 0)
    image = ax.imshow(fractions, cmap="Blues", vmin=0.0, vmax=1.0, aspect="auto")
    for i in range(counts.shape[0]):
        for j in range(counts.shape[1]):
            ax.text(j, i, f"{int(counts[i, j])}", ha="center", va="center", fontsize=9,
                    color="white" if fractions[i, j] > 0.6 else "black")
    ax.set_xticks(range(n), ["missed"] + names[1:], fontsize=8)
    ax.set_yticks(range(n - 1), [f"{name} ({int(t)})" for name, t in zip(names[1:], totals[:, 0], strict=True)],
                  fontsize=8)
    ax.set_xlabel("class at first alarm")
    ax.set_ylabel("true class (episodes)")
    fig.colorbar(image, ax=ax, label="fraction of the row [-]")
    if not counts.any():
        _note(ax, "no faulty episode")
    return fig


def _delays_figure(report: dict) -> Figure:
    """Detection delays [s] (first alarm − onset) of the detected faults, one row per fault class, on a log
    axis: one dot per episode, the median as a bar; delays under `DELAY_FLOOR_S` are drawn at it. The grace
    time and the latest useful time of the protocol are marked."""
    protocol = report.get("protocol") or {}
    grace, latest = _num(protocol.get("grace_s")), _num(protocol.get("latest_s"))
    n = len(FAULT_CLASSES)
    faulty = _faulty(report)
    n = max([n] + [int(r["true_class"]) + 1 for r in faulty])
    names, colours = _class_names(n), _class_colours(n)
    fig = _figure()
    ax = fig.add_subplot()
    ax.set_title(f"Detection delays of detected faults\n{_subtitle(report)}", fontsize=9)
    ax.set_xscale("log")
    rng = np.random.default_rng(0)
    everything = []
    labels = []
    for row, k in enumerate(range(1, n)):
        episodes = [r for r in faulty if int(r["true_class"]) == k]
        delays = np.array([_num(r.get("delay_s")) for r in episodes])
        delays = np.maximum(delays[np.isfinite(delays)], DELAY_FLOOR_S)
        labels.append(f"{names[k]} ({delays.size}/{len(episodes)})")
        if delays.size:
            everything.append(delays)
            y = row + rng.uniform(-0.18, 0.18, delays.size)
            ax.scatter(delays, y, s=14, color=colours[k], alpha=0.7, edgecolors="none")
            ax.plot([np.median(delays)] * 2, [row - 0.3, row + 0.3], color="black", lw=2)
    ax.set_yticks(range(n - 1), labels, fontsize=8)
    ax.set_ylim(n - 1.5, -0.5)
    ax.set_ylabel("true class (detected / episodes)")
    ax.set_xlabel("delay after onset [s] (log)")
    high = max([latest * 2 if math.isfinite(latest) else 1.0] + [float(d.max()) * 2 for d in everything])
    ax.set_xlim(DELAY_FLOOR_S / 2, high)
    if math.isfinite(grace) and grace > 0:
        ax.axvline(grace, color="tab:green", ls="--", lw=1, label=f"grace {grace:g} s")
    if math.isfinite(latest) and latest > 0:
        ax.axvline(latest, color="tab:red", ls="--", lw=1, label=f"latest {latest:g} s")
    ax.plot([], [], color="black", lw=2, label="median")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(axis="x", which="both", alpha=0.2)
    if not everything:
        _note(ax, "no fault detected")
    return fig


def _bin_means(x: np.ndarray, y: np.ndarray, bins: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Median of ``x`` and mean of ``y`` within quantile bins of ``x`` (empty bins dropped)."""
    if x.size == 0:
        return np.empty(0), np.empty(0)
    edges = np.unique(np.quantile(x, np.linspace(0.0, 1.0, min(bins, x.size) + 1)))
    if edges.size < 2:
        return np.array([np.median(x)]), np.array([y.mean()])
    index = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
    centres, means = [], []
    for b in range(edges.size - 1):
        inside = index == b
        if inside.any():
            centres.append(np.median(x[inside]))
            means.append(y[inside].mean())
    return np.array(centres), np.array(means)


def _detectability_figure(report: dict) -> Figure:
    """Credit [-] of each faulty episode against its detectability lag [s] (time from the onset until the
    fault became detectable, ``detectable_from_s − onset_s``; symmetric-log axis), one colour per class, with
    the mean credit in quantile bins of the lag. Episodes whose fault never became detectable are drawn in a
    separate panel on the right."""
    faulty = _faulty(report)
    n = max([len(FAULT_CLASSES)] + [int(r["true_class"]) + 1 for r in faulty])
    names, colours = _class_names(n), _class_colours(n)
    fig = _figure()
    ax, ax_never = fig.subplots(1, 2, sharey=True, width_ratios=(5, 1))
    fig.suptitle(f"Credit against detectability\n{_subtitle(report)}", fontsize=9)
    rng = np.random.default_rng(0)
    classes = np.array([int(r["true_class"]) for r in faulty], dtype=int)
    credit = np.array([_num(r.get("credit")) for r in faulty])
    lag = np.array([_num(r.get("detectable_from_s")) - _num(r.get("onset_s")) for r in faulty])
    credit = np.where(np.isfinite(credit), credit, 0.0)
    lag = np.maximum(lag, 0.0)  # a fault detectable from its onset
    known = np.isfinite(lag)
    for k in range(1, n):
        mine = classes == k
        if (mine & known).any():
            ax.scatter(lag[mine & known], credit[mine & known], s=16, color=colours[k], alpha=0.75,
                       edgecolors="none", label=names[k])
        if (mine & ~known).any():
            count = int((mine & ~known).sum())
            ax_never.scatter(k + rng.uniform(-0.25, 0.25, count), credit[mine & ~known], s=16, color=colours[k],
                             alpha=0.75, edgecolors="none", label=None if (mine & known).any() else names[k])
    centres, means = _bin_means(lag[known], credit[known])
    if centres.size:
        ax.plot(centres, means, color="black", marker="o", ms=4, lw=1.2, label="binned mean")
    if (~known).any():
        ax_never.axhline(credit[~known].mean(), color="black", lw=1.2)
    ax.set_xscale("symlog", linthresh=1e-2)
    ax.set_xlim(left=-2e-3)  # room for the markers at a lag of 0
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("detectability lag after onset [s] (symlog)")
    ax.set_ylabel("credit [-]")
    ax.grid(alpha=0.2)
    ax_never.set_xlim(0.5, n - 0.5)
    ax_never.set_xticks([])
    ax_never.set_xlabel(f"never\ndetectable ({int((~known).sum())})", fontsize=8)
    if ax.get_legend_handles_labels()[0] or ax_never.get_legend_handles_labels()[0]:
        handles, labels = ax.get_legend_handles_labels()
        extra = ax_never.get_legend_handles_labels()
        fig.legend(handles + extra[0], labels + extra[1], fontsize=7, loc="outside lower center", ncols=5,
                   frameon=False)
    if not faulty:
        _note(ax, "no faulty episode")
    elif not known.any():
        _note(ax, "no fault became detectable")
    return fig


def write_figures(report: dict, out_dir: str | Path) -> dict[str, Path]:
    """Write the figures of ``report`` (from `ema_env.scoring.score`) into ``out_dir``: ``confusion.png`` (the
    confusion matrix at the first alarm, counts of episodes), ``delays.png`` (detection delays of the detected
    faults per class [s], log axis, grace and latest times marked) and ``score_vs_detectability.png`` (credit
    [-] of each faulty episode against the lag [s] after which its fault became detectable). Return their
    paths by name."""
    out = Path(out_dir)
    figures = {"confusion": _confusion_figure, "delays": _delays_figure,
               "score_vs_detectability": _detectability_figure}
    return {name: _save(draw(report), out / f"{name}.png") for name, draw in figures.items()}


def _splits(rows: Iterable[dict]) -> list[str]:
    seen = list(dict.fromkeys(str(r.get("split", "?")) for r in rows))
    return [s for s in SPLIT_ORDER if s in seen] + [s for s in seen if s not in SPLIT_ORDER]


def _leaderboard_figure(rows: Sequence[dict], title: str | None = None) -> Figure:
    """Score per detector, one bar per split (never pooled), 95 % CIs as error bars, sanity rows hatched grey;
    the axis stops at `SCORE_AXIS_MIN` and a bar below it is annotated with its score."""
    splits = _splits(rows)
    table: dict[tuple[str, str], dict] = {(str(r.get("detector", "?")), str(r.get("split", "?"))): r for r in rows}
    sanity = {name for (name, _), r in table.items() if r.get("sanity")}
    ranking = splits[0] if splits else ""

    def key(name: str) -> tuple[bool, float]:
        value = _num(table.get((name, ranking), {}).get("score"))
        return name in sanity, -value if math.isfinite(value) else math.inf

    detectors = sorted(dict.fromkeys(name for name, _ in table), key=key)
    fig = _figure((FIGSIZE[0], max(FIGSIZE[1], 1.6 + 0.45 * len(detectors) * max(1, len(splits)) ** 0.5)))
    ax = fig.add_subplot()
    ax.set_title(title or "Score per detector and split", fontsize=9)
    if not detectors:
        _note(ax, "no score")
        return fig
    values = [_num(v) for r in rows for v in [r.get("score"), *(r.get("score_ci95") or [])]]
    finite = [v for v in values if math.isfinite(v)]
    low = max(SCORE_AXIS_MIN, min([0.0, *finite]) - 10.0)
    high = max([110.0] + [v + 5.0 for v in finite])
    width = 0.8 / max(1, len(splits))
    for s, split in enumerate(splits):
        colour = f"C{s}"
        for d, name in enumerate(detectors):
            row = table.get((name, split))
            if row is None:
                continue
            y = d - 0.4 + width * (s + 0.5)
            value = _num(row.get("score"))
            if not math.isfinite(value):
                ax.text(0.0, y, " n/a", va="center", fontsize=7, color="0.4")
                continue
            shown = max(value, low)
            hatch = "//" if row.get("sanity") else None
            face = "0.82" if row.get("sanity") else colour
            ax.barh(y, shown, height=width * 0.9, color=face, edgecolor=colour, hatch=hatch, lw=1)
            ci = [_num(v) for v in (row.get("score_ci95") or [])]
            if len(ci) == 2 and all(math.isfinite(v) for v in ci):
                lo, hi = max(min(ci), low), max(ci)
                ax.errorbar(shown, y, xerr=[[max(shown - lo, 0.0)], [max(hi - shown, 0.0)]], fmt="none",
                            ecolor="black", elinewidth=0.8, capsize=2)
            if value < low:
                ax.text(low, y, f" {value:.0f} ◂", va="center", ha="left", fontsize=7, color="black")
    ax.axvline(0.0, color="black", lw=0.8)
    ax.axvline(100.0, color="black", lw=0.8, ls="--")
    ax.set_xlim(low, high)
    ax.set_yticks(range(len(detectors)), [f"{n} (sanity)" if n in sanity else n for n in detectors], fontsize=8)
    for label in ax.get_yticklabels():
        if label.get_text().endswith("(sanity)"):
            label.set_color("0.45")
            label.set_fontstyle("italic")
    ax.set_ylim(len(detectors) - 0.5, -0.5)
    ax.set_xlabel(f"score [-] (100 = every fault detected within the grace time; axis cut at {low:.0f})")
    ax.grid(axis="x", alpha=0.2)
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=f"C{s}", edgecolor=f"C{s}", label=split) for s, split in enumerate(splits)]
    if sanity:
        handles.append(Patch(facecolor="0.82", edgecolor="0.3", hatch="//", label="sanity row"))
    ax.legend(handles=handles, fontsize=7, loc="lower right")
    return fig


def plot_leaderboard(rows: Sequence[dict], path: str | Path, title: str | None = None) -> Path:
    """Draw into ``path`` (PNG) the score [-] of each detector as horizontal bars, the splits (``test``,
    ``test_shift``, ...) side by side and never pooled, with their 95 % CIs as error bars, the sanity rows
    (``"sanity": True``) hatched grey, lines at 0 and 100; scores below `SCORE_AXIS_MIN` are cut at it and
    annotated with their value. ``rows``: dicts with ``detector``, ``split``, ``score``, optional
    ``score_ci95`` ([lo, hi]) and ``sanity``. Return ``path``."""
    return _save(_leaderboard_figure(rows, title), path)


def _class_recall_figure(rows: Sequence[dict], title: str | None = None) -> Figure:
    """Heat map of the recall [-] per detector (rows) and fault class (columns), one panel per split."""
    splits = _splits(rows)
    detectors = list(dict.fromkeys(str(r.get("detector", "?")) for r in rows))
    classes = list(FAULT_CLASSES[1:])
    classes += [c for r in rows for c in (r.get("recall_by_class") or {}) if c not in classes]
    classes = list(dict.fromkeys(classes))
    height = max(FIGSIZE[1], 1.8 + 0.35 * len(detectors))
    fig = _figure((FIGSIZE[0] if len(splits) < 2 else FIGSIZE[0] * 1.4, height))
    axes = fig.subplots(1, max(1, len(splits)), sharey=True, squeeze=False)[0]
    fig.suptitle(title or "Recall per fault class", fontsize=9)
    if not detectors:
        _note(axes[0], "no recall")
        return fig
    table = {(str(r.get("detector", "?")), str(r.get("split", "?"))): r.get("recall_by_class") or {} for r in rows}
    image = None
    for ax, split in zip(axes, splits, strict=False):
        values = np.array([[_num(table.get((d, split), {}).get(c)) for c in classes] for d in detectors])
        image = ax.imshow(np.ma.masked_invalid(values), cmap="viridis", vmin=0.0, vmax=1.0, aspect="auto")
        for i in range(len(detectors)):
            for j in range(len(classes)):
                v = values[i, j]
                ax.text(j, i, "—" if not math.isfinite(v) else f"{v:.2f}", ha="center", va="center", fontsize=7,
                        color="black" if math.isfinite(v) and v > 0.6 else "white" if math.isfinite(v) else "0.4")
        ax.set_title(split, fontsize=9)
        ax.set_xticks(range(len(classes)), classes, fontsize=7, rotation=20)
        ax.set_yticks(range(len(detectors)), detectors, fontsize=8)
    if image is not None:
        fig.colorbar(image, ax=list(axes), label="recall [-]")
    return fig


def plot_class_recall(rows: Sequence[dict], path: str | Path, title: str | None = None) -> Path:
    """Draw into ``path`` (PNG) a heat map of the recall [-] (fraction of the faults of a class detected in
    time) per detector and fault class, one panel per split, values annotated (— where missing). ``rows``:
    dicts with ``detector``, ``split`` and ``recall_by_class`` ({class name: recall}). Return ``path``."""
    return _save(_class_recall_figure(rows, title), path)
