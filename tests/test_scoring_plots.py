"""The figures of a score report and of the leaderboard: written as valid PNGs, with the plotted data right,
and drawn without crashing when nothing was detected or nothing is faulty."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("matplotlib")

from ema_env.faults import FAULT_CLASSES  # noqa: E402
from ema_env.scoring import plots  # noqa: E402

NAN = math.nan
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
N = len(FAULT_CLASSES)


def _episode(episode_id: int, true_class: int, onset: float = NAN, detectable: float = NAN, delay: float = NAN,
             cls: int = 0, credit: float = 0.0, false_alarms: int = 0) -> dict:
    first = onset + delay if math.isfinite(delay) else NAN
    return {"episode_id": episode_id, "true_class": true_class, "onset_s": onset, "detectable_from_s": detectable,
            "first_alarm_s": first, "delay_s": delay,
            "delay_from_detectable_s": first - detectable if math.isfinite(first) else NAN,
            "class_at_first_alarm": cls, "credit": credit, "false_alarms": false_alarms, "severity": 0.5,
            "ambient_temperature_degc": 20.0}


def _report(episodes: list[dict]) -> dict:
    confusion = [[0] * N for _ in range(N)]
    for e in episodes:
        if e["true_class"]:
            missed = not math.isfinite(e["delay_s"]) or e["delay_s"] > 2.0
            confusion[e["true_class"]][0 if missed else e["class_at_first_alarm"]] += 1
    return {"detector": "residual", "split": "test", "dataset": "ema-fdi-v1",
            "protocol": {"name": "standard", "version": "1.0", "grace_s": 0.05, "latest_s": 2.0},
            "score": 42.0, "score_ci95": [30.0, 55.0], "confusion_at_first_alarm": confusion,
            "episodes_results": episodes}


@pytest.fixture
def report() -> dict:
    return _report([
        _episode(0, 0),
        _episode(1, 0, false_alarms=1),
        _episode(2, 1, onset=1.0, detectable=1.0, delay=0.0, cls=1, credit=1.0),
        _episode(3, 1, onset=1.0, detectable=1.002, delay=0.01, cls=1, credit=1.0),
        _episode(4, 1, onset=2.0, detectable=2.0, delay=0.02, cls=2, credit=0.5),
        _episode(5, 2, onset=1.0, detectable=3.5, delay=3.0, cls=2, credit=0.0),
        _episode(6, 2, onset=1.0, detectable=NAN),
        _episode(7, 3, onset=0.5, detectable=1.5, delay=1.2, cls=3, credit=0.41),
        _episode(8, 4, onset=1.0, detectable=1.0, delay=0.004, cls=4, credit=1.0),
        _episode(9, 4, onset=1.0, detectable=1.01),
    ])


def _assert_png(path, min_bytes: int = 5_000) -> None:
    assert path.is_file()
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert len(data) > min_bytes


def _texts(fig) -> list[str]:
    return [t.get_text() for ax in fig.axes for t in ax.texts]


def test_write_figures_writes_three_pngs(report, tmp_path):
    paths = plots.write_figures(report, tmp_path / "figs")
    assert set(paths) == {"confusion", "delays", "score_vs_detectability"}
    for name, path in paths.items():
        assert path == tmp_path / "figs" / f"{name}.png"
        _assert_png(path)


def test_confusion_figure_annotates_fault_rows_counts(report):
    fig = plots._confusion_figure(report)
    ax = fig.axes[0]
    counts = [int(t.get_text()) for t in ax.texts]
    assert len(counts) == (N - 1) * N  # fault rows only, every column
    expected = [v for row in report["confusion_at_first_alarm"][1:] for v in row]
    assert counts == expected
    assert sum(counts) == 8
    assert [t.get_text() for t in ax.get_xticklabels()] == ["missed", *FAULT_CLASSES[1:]]
    assert ax.get_yticklabels()[0].get_text() == "jam (3)"
    assert "residual on ema-fdi-v1 (test), protocol standard 1.0" in ax.get_title()


def test_delays_figure_plots_detected_delays_on_log_axis(report):
    fig = plots._delays_figure(report)
    ax = fig.axes[0]
    assert ax.get_xscale() == "log"
    xs = sorted(float(x) for c in ax.collections for x in c.get_offsets()[:, 0])
    assert xs == pytest.approx([plots.DELAY_FLOOR_S, 0.004, 0.01, 0.02, 1.2, 3.0])
    assert {float(line.get_xdata()[0]) for line in ax.lines if line.get_linestyle() == "--"} == {0.05, 2.0}
    assert [t.get_text() for t in ax.get_yticklabels()] == ["jam (3/3)", "wear (1/2)", "cooling_loss (1/1)",
                                                           "free_run (1/2)"]


def test_detectability_figure_separates_never_detectable(report):
    fig = plots._detectability_figure(report)
    ax, ax_never = fig.axes[:2]
    lags = sorted(float(x) for c in ax.collections for x in c.get_offsets()[:, 0])
    assert lags == pytest.approx([0.0, 0.0, 0.0, 0.002, 0.01, 1.0, 2.5])
    never = [float(y) for c in ax_never.collections for y in c.get_offsets()[:, 1]]
    assert never == [0.0]
    assert "never\ndetectable (1)" == ax_never.get_xlabel()
    assert any(line.get_label() == "binned mean" for line in ax.lines)


@pytest.mark.parametrize("episodes", [
    [_episode(0, 0), _episode(1, 0)],  # all healthy
    [_episode(1, 1, onset=1.0, detectable=1.0), _episode(2, 3, onset=1.0, detectable=NAN)],  # nothing detected
    [_episode(1, 2, onset=1.0, detectable=NAN), _episode(2, 2, onset=1.0, detectable=NAN, delay=0.5, cls=2,
                                                          credit=0.8)],  # never detectable
    [],
], ids=["all_healthy", "nothing_detected", "nan_detectability", "no_episodes"])
def test_write_figures_copes_with_empty_cases(episodes, tmp_path):
    report = _report(episodes)
    paths = plots.write_figures(report, tmp_path)
    for path in paths.values():
        _assert_png(path, 3_000)
    notes = _texts(plots._delays_figure(report))
    if not any(e["true_class"] and math.isfinite(e["delay_s"]) for e in episodes):
        assert "no fault detected" in notes


def test_write_figures_accepts_a_json_round_trip(report, tmp_path):
    report["episodes_results"] = [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in e.items()}
                                  for e in report["episodes_results"]]
    del report["score_ci95"]
    for path in plots.write_figures(report, tmp_path).values():
        _assert_png(path)


LEADERBOARD = [
    {"detector": "residual", "split": "test", "score": 71.5, "score_ci95": [65.0, 78.0], "sanity": False},
    {"detector": "residual", "split": "test_shift", "score": 52.0, "score_ci95": [44.0, 60.0], "sanity": False},
    {"detector": "threshold", "split": "test", "score": 20.0, "score_ci95": [10.0, 30.0], "sanity": False},
    {"detector": "threshold", "split": "test_shift", "score": -15.0, "score_ci95": [-30.0, -2.0], "sanity": False},
    {"detector": "oracle", "split": "test", "score": 100.0, "score_ci95": [100.0, 100.0], "sanity": True},
    {"detector": "oracle", "split": "test_shift", "score": 100.0, "sanity": True},
    {"detector": "always", "split": "test", "score": -300.0, "score_ci95": [-320.0, -280.0], "sanity": True},
    {"detector": "always", "split": "test_shift", "score": -310.0, "score_ci95": [-330.0, -290.0], "sanity": True},
]


def test_leaderboard_bars_per_split_clipped_and_annotated(tmp_path):
    _assert_png(plots.plot_leaderboard(LEADERBOARD, tmp_path / "leaderboard.png"))
    fig = plots._leaderboard_figure(LEADERBOARD)
    ax = fig.axes[0]
    assert ax.get_xlim()[0] == plots.SCORE_AXIS_MIN
    bars = {round(p.get_y() + p.get_height() / 2, 3): p.get_width() for p in ax.patches}
    assert len(bars) == len(LEADERBOARD)  # one bar per detector and split, never pooled
    assert sorted(bars.values()) == sorted([71.5, 52.0, 20.0, -15.0, 100.0, 100.0, -100.0, -100.0])
    assert sorted(t.get_text().strip() for t in ax.texts) == ["-300 ◂", "-310 ◂"]
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert labels == ["residual", "threshold", "oracle (sanity)", "always (sanity)"]
    hatched = [p for p in ax.patches if p.get_hatch()]
    assert len(hatched) == 4
    assert {0.0, 100.0} <= {float(line.get_xdata()[0]) for line in ax.lines}


def test_leaderboard_without_very_negative_scores_and_empty(tmp_path):
    fig = plots._leaderboard_figure(LEADERBOARD[:4])
    assert fig.axes[0].get_xlim()[0] == pytest.approx(-40.0)
    assert not fig.axes[0].texts
    _assert_png(plots.plot_leaderboard([], tmp_path / "empty.png"), 2_000)


RECALL = [
    {"detector": "residual", "split": "test",
     "recall_by_class": {"jam": 0.9, "wear": 0.5, "cooling_loss": 0.25, "free_run": 1.0}},
    {"detector": "residual", "split": "test_shift",
     "recall_by_class": {"jam": 0.8, "wear": 0.4, "cooling_loss": 0.2, "free_run": 0.95}},
    {"detector": "threshold", "split": "test", "recall_by_class": {"jam": 0.6, "wear": 0.0, "free_run": 0.7}},
]


def test_class_recall_two_panels_annotated(tmp_path):
    _assert_png(plots.plot_class_recall(RECALL, tmp_path / "recall.png"))
    fig = plots._class_recall_figure(RECALL)
    test, shift = fig.axes[:2]
    assert (test.get_title(), shift.get_title()) == ("test", "test_shift")
    assert [t.get_text() for t in test.texts] == ["0.90", "0.50", "0.25", "1.00", "0.60", "0.00", "—", "0.70"]
    assert [t.get_text() for t in shift.texts][:4] == ["0.80", "0.40", "0.20", "0.95"]
    assert [t.get_text() for t in shift.texts][4:] == ["—"] * 4
    assert [t.get_text() for t in test.get_xticklabels()] == list(FAULT_CLASSES[1:])
    _assert_png(plots.plot_class_recall([], tmp_path / "empty.png"), 2_000)


def test_missing_matplotlib_names_the_extra(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_matplotlib(name, *args, **kwargs):
        if name.startswith("matplotlib"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    with pytest.raises(ImportError, match=r'pip install "ema-env\[plot\]"'):
        plots._confusion_figure({})
