"""The scorer on a generated dataset: the sanity rows bound the score, causality is enforced, bad outputs
are refused by name."""

import numpy as np
import pytest

pytest.importorskip("pyarrow")

import ema_env.data  # noqa: E402
from detectors.base import N_CLASSES, Detector  # noqa: E402
from detectors.sanity import Always, Never, Oracle  # noqa: E402
from ema_env.scoring import score  # noqa: E402


@pytest.fixture(scope="module")
def train(mini_dataset):
    return ema_env.data.load(mini_dataset[1], split="train")


def test_oracle_scores_100_never_0_and_always_far_below(train):
    never, oracle, always = (score(d, train, bootstrap=0) for d in (Never(), Oracle(), Always()))
    assert never["score"] == 0.0 and never["false_alarms"] == 0
    assert oracle["score"] == pytest.approx(100.0) and oracle["event_recall"] == 1.0
    assert oracle["isolation_accuracy_at_first_alarm"] == 1.0 and oracle["false_alarms"] == 0
    assert always["score"] < -50.0 and always["healthy_episodes_with_alarm"] == 1.0   # 1 s episodes: one cooldown
    assert oracle["recipe_hash"] == train.manifest["recipe_hash"] and oracle["split"] == "train"
    assert len(oracle["episodes_results"]) == len(train)


class _PeeksAhead(Detector):
    """Alarms one sample before the fault's signature would allow: it reads the next sample."""

    name = "peeks-ahead"

    def detect(self, episode):
        x = episode["X"][:, 0]
        nxt = np.append(x[1:], x[-1])                    # the next sample: not causal
        alarm = np.abs(nxt - x) > 0.0
        proba = np.zeros((x.size, N_CLASSES))
        proba[:, 1] = 1.0
        return alarm.astype(float), alarm, proba


class _WrongLength(Never):
    name = "wrong-length"

    def detect(self, episode):
        s, a, p = super().detect(episode)
        return s[:-1], a[:-1], p[:-1]


class _NaNScore(Never):
    name = "nan-score"

    def detect(self, episode):
        s, a, p = super().detect(episode)
        return s * np.nan, a, p


def test_a_detector_that_peeks_ahead_is_refused_by_name(train):
    with pytest.raises(ValueError, match="'peeks-ahead' is not causal"):
        score(_PeeksAhead(), train, bootstrap=0)


@pytest.mark.parametrize("detector, message", [(_WrongLength(), "shapes"), (_NaNScore(), "finite")])
def test_bad_detector_outputs_are_refused_by_name(train, detector, message):
    with pytest.raises(ValueError, match=f"{detector.name}.*{message}"):
        score(detector, train, bootstrap=0)


def test_the_command_line_scores_a_registered_or_a_user_detector(mini_dataset, tmp_path):
    """``ema-env score`` with a short name (entry points) and with module:Class writes the JSON, the
    per-episode CSV from which the score is recomputed, and the Markdown."""
    import csv
    import json
    import subprocess
    import sys

    from ema_env.scoring import PROFILES
    root = mini_dataset[1]
    for spec, expected in (("oracle", 100.0), ("detectors.sanity:Never", 0.0)):
        out = tmp_path / spec.replace(":", "_")
        done = subprocess.run([sys.executable, "-m", "ema_env", "score", "--detector", spec, "--dataset", str(root),
                               "--split", "train", "--out", str(out)], capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        report = json.loads((out / "report.json").read_text())
        assert report["score"] == pytest.approx(expected)
        rows = list(csv.DictReader((out / "episodes.csv").open()))
        faulty = [r for r in rows if int(r["true_class"]) != 0]
        recomputed = 100.0 * (sum(float(r["credit"]) for r in rows) - PROFILES["standard"].false_alarm_weight
                              * sum(int(r["false_alarms"]) for r in rows)) / len(faulty)
        assert recomputed == pytest.approx(report["score"])
        md = (out / "report.md").read_text()
        assert "| score (95 % CI) |" in md and "![Detection delays](delays.png)" in md
        assert (out / "delays.png").is_file()
    bad = subprocess.run([sys.executable, "-m", "ema_env", "score", "--detector", "bogus", "--dataset", str(root),
                          "--out", str(tmp_path / "x")], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 1 and "unknown detector 'bogus'" in bad.stderr and "oracle" in bad.stderr


class _PeeksAtTest(Never):
    """Sets its threshold from the test split's labels: refused."""

    name = "peeks-at-test"

    def fit(self, train, val=None):
        test = ema_env.data.load(train.root, split="test", verify=False)
        self.threshold_ = float(test.episodes.column("fault_onset_s").to_numpy().mean())
        return self


class _ReturnsNothing(Never):
    name = "returns-nothing"

    def fit(self, train, val=None):
        self.fitted_ = True


def test_a_detector_that_reads_test_labels_while_fitting_is_refused(mini_dataset):
    from ema_env.scoring import fit_detector
    with pytest.warns(UserWarning, match="verify=False"), pytest.raises(ValueError, match="'peeks-at-test' opened "
                                                                        "split.s. test while fitting"):
        fit_detector(_PeeksAtTest(), mini_dataset[1])
    with pytest.raises(ValueError, match="'returns-nothing': fit.. must return the detector"):
        fit_detector(_ReturnsNothing(), mini_dataset[1])
    assert fit_detector(Never(), mini_dataset[1]).name == "never"


def test_random_alarms_at_the_train_fault_rate_scores_at_most_0_and_streams_as_it_detects(mini_dataset, train):
    from detectors.sanity import Random
    from ema_env.scoring import fit_detector
    detector = fit_detector(Random(), mini_dataset[1])
    faults = int((train.episodes.column("fault_class_id").to_numpy() > 0).sum())
    hours = float(train.episodes.column("n_samples").to_numpy().sum()) * train.sample_period_s / 3600.0
    assert detector.alarms_per_hour_ == pytest.approx(faults / hours)
    report = score(detector, train, bootstrap=0)
    assert report["score"] <= 0.0 and report["false_alarms"] > 0
    assert abs(report["auc_pr"] - report["auc_pr_chance"]) < 0.05          # a random score ranks nothing
    e = train.episode(int(train.episode_ids[1]))
    batch = detector.detect({"time_s": e["time_s"], "X": e["X"], "channels": train.channels})
    detector.reset(train.channels, train.sample_period_s)
    stream = [detector.update(x) for x in e["X"]]
    for k, out in enumerate(batch):
        assert np.array_equal(out, np.array([s[k] for s in stream]))
    assert 0.0 < batch[1].mean() < 0.5


def test_report_has_the_sample_rates_auc_pr_bins_and_hashes(train):
    report = score(Oracle(), train, bootstrap=100)
    assert report["detection_rate"] == 1.0 and report["false_alarm_rate"] == 0.0
    assert report["missed_detection_rate"] == 0.0 and report["mean_sample_cost"] == 0.0
    assert report["auc_pr"] == pytest.approx(1.0) and 0.0 < report["auc_pr_chance"] < 1.0
    assert report["isolation_accuracy_at_latest"] == 1.0 and report["true_class_probability_mean"] == 1.0
    assert set(report["bins"]) == {"fault_class", "severity", "ambient_temperature_degc", "detectability"}
    assert report["bins"]["fault_class"]["jam"]["score"] == pytest.approx(100.0)
    assert len(report["manifest_sha256"]) == 64 and report["compute_time_per_sample_s"] > 0.0
    assert report["sanity"] is True


def test_the_documented_user_detector_runs_through_the_command_line(mini_dataset, tmp_path):
    import json
    import os
    import re
    import subprocess
    import sys
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "detectors" / "README.md").read_text()
    code = re.search(r"A complete detector.*?```python\n(.*?)```", doc, re.S).group(1)
    (tmp_path / "my_detector.py").write_text(code)
    out = tmp_path / "mine"
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    done = subprocess.run([sys.executable, "-m", "ema_env", "score", "--detector", "my_detector:TrackingError",
                           "--dataset", str(mini_dataset[1]), "--split", "test", "--out", str(out)],
                          capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["detector"] == "tracking-error" and report["episodes"] == 5
    assert report["score"] > 0.0 and report["event_recall"] > 0.0          # it finds some faults
