"""The window-statistics baseline (`detectors.features.Features`) on a freshly generated ema-fdi-mini: fitting,
the val-fitted threshold, streaming against batch, causality, determinism and its errors."""

import importlib
import sys

import numpy as np
import pytest

pytest.importorskip("pyarrow")
pytest.importorskip("sklearn")

from detectors.base import N_CLASSES  # noqa: E402
from detectors.features import FEATURE_NAMES, Features  # noqa: E402
from ema_env.scoring import check_causality  # noqa: E402

#: Small classifier settings that keep each fit on the mini dataset to about a second.
SMALL = {"max_iter": 20, "max_leaf_nodes": 15, "max_train_windows": 2000}


@pytest.fixture(scope="module")
def splits(mini_dataset):
    from ema_env.data import load
    _, root = mini_dataset
    return {split: load(root, split) for split in ("train", "val", "test")}


@pytest.fixture(scope="module")
def fitted(splits):
    return Features(random_state=0, **SMALL).fit(splits["train"], splits["val"])


def _inputs(dataset, episode_id):
    e = dataset.episode(int(episode_id))
    return {"time_s": e["time_s"], "X": e["X"], "channels": tuple(dataset.channels)}, e


def _faulty_id(dataset):
    classes = dataset.episodes.column("fault_class_id").to_numpy()
    return dataset.episode_ids[np.flatnonzero(classes > 0)[0]]


def test_init_stores_only_parameters_and_fit_sets_fitted_attributes(splits, fitted):
    fresh = Features(hop=10, debounce=2)
    assert fresh.get_params()["hop"] == 10 and fresh.get_params()["debounce"] == 2
    assert not any(k.endswith("_") for k in vars(fresh))
    for attribute in ("estimator_", "classes_", "threshold_", "val_false_alarm_rate_", "sample_period_s_",
                      "n_train_windows_"):
        assert hasattr(fitted, attribute), attribute
    assert set(fitted.get_params()) == set(fresh.get_params())
    assert fitted.classes_[0] == 0 and fitted.classes_.size > 1
    assert 0.0 <= fitted.threshold_ <= 1.0
    assert fitted.sample_period_s_ == pytest.approx(splits["train"].sample_period_s)
    n_eval = sum(fitted.eval_indices(n).size for n in splits["train"].sample_counts)
    assert 0 < fitted.n_train_windows_ <= min(n_eval, SMALL["max_train_windows"])
    X = splits["train"].episode(int(splits["train"].episode_ids[0]))["X"]
    assert fitted.features(X, fitted.sample_period_s_).shape == (fitted.eval_indices(X.shape[0]).size,
                                                                 len(FEATURE_NAMES))


def test_outputs_have_the_contract_shapes_and_hold_between_evaluations(splits, fitted):
    inputs, _ = _inputs(splits["test"], _faulty_id(splits["test"]))
    score, alarm, proba = fitted.detect(inputs)
    n = inputs["time_s"].size
    assert score.shape == (n,) and alarm.shape == (n,) and alarm.dtype == bool and proba.shape == (n, N_CLASSES)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    np.testing.assert_allclose(score, 1.0 - proba[:, 0])
    hop = fitted.hop
    assert np.all(score[:hop - 1] == 0.0) and not alarm[:hop - 1].any() and np.all(proba[:hop - 1, 0] == 1.0)
    blocks = score[hop - 1:hop - 1 + hop * ((n - hop + 1) // hop)].reshape(-1, hop)
    assert np.all(blocks == blocks[:, :1])


def _healthy_alarm_fraction(detector, dataset):
    alarmed = healthy = 0
    for episode_id in dataset.episode_ids:
        inputs, e = _inputs(dataset, episode_id)
        _, alarm, _ = detector.detect(inputs)
        mask = e["class_id"] == 0
        alarmed += int(alarm[mask].sum())
        healthy += int(mask.sum())
    return alarmed / healthy


def test_threshold_comes_from_the_val_healthy_samples(splits, fitted):
    target = fitted.target_false_alarm_rate
    assert fitted.val_false_alarm_rate_ <= target
    assert _healthy_alarm_fraction(fitted, splits["val"]) <= target + 0.02
    strict = Features(target_false_alarm_rate=1.0e-9, random_state=0, **SMALL).fit(splits["train"], splits["val"])
    assert strict.threshold_ >= fitted.threshold_
    assert _healthy_alarm_fraction(strict, splits["val"]) == 0.0
    loose = Features(target_false_alarm_rate=0.2, debounce=1, random_state=0, **SMALL).fit(splits["train"],
                                                                                           splits["val"])
    assert loose.threshold_ <= fitted.threshold_
    assert _healthy_alarm_fraction(loose, splits["val"]) <= 0.2 + 0.02


def test_streaming_gives_the_batch_outputs(splits, fitted):
    inputs, _ = _inputs(splits["test"], _faulty_id(splits["test"]))
    score, alarm, proba = fitted.detect(inputs)
    fitted.reset(inputs["channels"], float(inputs["time_s"][1] - inputs["time_s"][0]))
    stream = [fitted.update(sample) for sample in inputs["X"]]
    assert np.array_equal(score, np.array([s for s, _, _ in stream]))
    assert np.array_equal(alarm, np.array([a for _, a, _ in stream]))
    assert np.array_equal(proba, np.array([p for _, _, p in stream]))


def test_detector_is_causal(splits, fitted):
    check_causality(fitted, splits["test"], checks=3, seed=1)
    inputs, _ = _inputs(splits["test"], _faulty_id(splits["test"]))
    cut = 437
    changed = dict(inputs, X=inputs["X"].copy())
    changed["X"][cut:] *= -3.0
    for whole, part in zip(fitted.detect(inputs), fitted.detect(changed), strict=True):
        assert np.array_equal(whole[:cut], part[:cut])


def test_outputs_are_deterministic_for_a_random_state(splits, fitted):
    again = Features(random_state=0, **SMALL).fit(splits["train"], splits["val"])
    assert again.threshold_ == fitted.threshold_
    inputs, _ = _inputs(splits["test"], _faulty_id(splits["test"]))
    for a, b in zip(fitted.detect(inputs), again.detect(inputs), strict=True):
        assert np.array_equal(a, b)


def test_bad_input_names_the_parameter(splits, fitted):
    inputs, _ = _inputs(splits["test"], splits["test"].episode_ids[0])
    no_torque = dict(inputs, channels=tuple(c for c in inputs["channels"] if c != "torque_motor_nm"),
                     X=inputs["X"][:, [j for j, c in enumerate(inputs["channels"]) if c != "torque_motor_nm"]])
    with pytest.raises(ValueError, match=r"episode\['channels'\].*torque_motor_nm"):
        fitted.detect(no_torque)
    with pytest.raises(ValueError, match=r"episode\['X'\] must have shape"):
        fitted.detect(dict(inputs, X=inputs["X"][:, :3]))
    with pytest.raises(ValueError, match=r"episode\['time_s'\] step"):
        fitted.detect(dict(inputs, time_s=inputs["time_s"] * 2.0))
    with pytest.raises(ValueError, match="window_length must be an integer >= 2, got 0"):
        Features(window_length=0).fit(splits["train"], splits["val"])
    with pytest.raises(ValueError, match="thermal_window_length must be >= window_length"):
        Features(window_length=300, thermal_window_length=100).fit(splits["train"], splits["val"])
    with pytest.raises(ValueError, match=r"target_false_alarm_rate must be a number in \(0.0, 1.0\), got 1.5"):
        Features(target_false_alarm_rate=1.5).fit(splits["train"], splits["val"])
    with pytest.raises(RuntimeError, match="not fitted"):
        Features().detect(inputs)
    fitted.reset(inputs["channels"], fitted.sample_period_s_)
    with pytest.raises(ValueError, match=r"sample must have shape \(8,\)"):
        fitted.update(np.zeros(3))
    with pytest.raises(ValueError, match=r"channels lacks channel\(s\) \['x_motor_m'\]"):
        fitted.reset(tuple(c for c in inputs["channels"] if c != "x_motor_m"), fitted.sample_period_s_)


def test_missing_scikit_learn_is_a_clear_import_error(splits, monkeypatch):
    for name in ("sklearn", "sklearn.base", "sklearn.ensemble"):
        monkeypatch.setitem(sys.modules, name, None)
    monkeypatch.delitem(sys.modules, "detectors.features")
    module = importlib.import_module("detectors.features")
    with pytest.raises(ImportError, match=r'pip install "ema-env\[ml\]"'):
        module.Features(**SMALL).fit(splits["train"], splits["val"])
