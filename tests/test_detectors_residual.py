"""The residual and CUSUM baselines on a generated mini dataset: fitted thresholds, the healthy alarm rate,
alarms after a jam's onset, batch equal to streaming, causality, and bad input refused by name."""

import numpy as np
import pytest

pytest.importorskip("pyarrow")

import ema_env.data  # noqa: E402
from detectors.base import N_CLASSES  # noqa: E402
from detectors.cusum import Cusum, cusum  # noqa: E402
from detectors.residual import STATISTICS, Residual, ResidualRaw  # noqa: E402
from ema_env.scoring import check_causality  # noqa: E402


@pytest.fixture(scope="module")
def splits(mini_dataset):
    root = mini_dataset[1]
    return ema_env.data.load(root, "train"), ema_env.data.load(root, "val")


@pytest.fixture(scope="module")
def fitted(splits):
    train, val = splits
    return {"residual": Residual().fit(train, val), "cusum": Cusum().fit(train, val)}


def _inputs(dataset, episode_id):
    e = dataset.episode(int(episode_id))
    return {"time_s": e["time_s"], "X": e["X"], "channels": tuple(dataset.channels)}, e


def _episodes_of_class(dataset, class_id):
    table = dataset.episodes
    ids = table.column("episode_id").to_numpy()
    return ids[table.column("fault_class_id").to_numpy() == class_id]


@pytest.mark.parametrize("name", ["residual", "cusum"])
def test_fit_sets_thresholds_and_keeps_the_healthy_alarm_rate(fitted, splits, name):
    det = fitted[name]
    assert det.thresholds_.shape == (len(STATISTICS),) and np.all(np.isfinite(det.thresholds_))
    assert np.all(det.thresholds_ > 0.0) and det.sample_period_s_ == pytest.approx(1e-3)
    assert 0.0 <= det.healthy_alarm_fraction_ <= det.target_false_alarm_rate + 0.5
    train = splits[0]
    on = []
    for episode_id in _episodes_of_class(train, 0):
        inputs, _ = _inputs(train, episode_id)
        _, alarm, _ = det.detect(inputs)
        on.append(alarm.mean())
    # thresholds are quantiles of the maxima over the train and val healthy segments, times a margin > 1
    assert np.mean(on) <= det.target_false_alarm_rate + 0.05


@pytest.mark.parametrize("name", ["residual", "cusum"])
def test_jam_alarms_come_after_the_onset_and_say_jam(fitted, splits, name):
    det = fitted[name]
    train = splits[0]
    table = train.episodes
    onsets = dict(zip(table.column("episode_id").to_numpy(), table.column("fault_onset_s").to_numpy(), strict=True))
    kinds = dict(zip(table.column("episode_id").to_numpy(), table.column("jam_kind").to_pylist(), strict=True))
    detected = 0
    for episode_id in _episodes_of_class(train, 1):
        inputs, _ = _inputs(train, episode_id)
        score, alarm, proba = det.detect(inputs)
        assert score.shape == alarm.shape == (inputs["time_s"].size,) and proba.shape == (alarm.size, N_CLASSES)
        assert np.allclose(proba.sum(axis=1), 1.0)
        if alarm.any():
            first = int(np.argmax(alarm))
            assert inputs["time_s"][first] >= onsets[episode_id]
            if kinds[episode_id] == "full":
                assert 1 + int(np.argmax(proba[first, 1:])) == 1
            detected += 1
    assert detected >= 1


@pytest.mark.parametrize("name", ["residual", "cusum"])
def test_streaming_equals_batch(fitted, splits, name):
    det = fitted[name]
    train = splits[0]
    for episode_id in (_episodes_of_class(train, 1)[0], _episodes_of_class(train, 4)[0]):
        inputs, _ = _inputs(train, episode_id)
        score, alarm, proba = det.detect(inputs)
        n = 400
        det.reset(inputs["channels"], 1e-3)
        out = [det.update(sample) for sample in inputs["X"][:n]]
        assert np.array_equal([o[0] for o in out], score[:n])
        assert np.array_equal([o[1] for o in out], alarm[:n])
        assert np.array_equal(np.array([o[2] for o in out]), proba[:n])


def test_causality_check_passes(fitted, splits):
    for det in fitted.values():
        check_causality(det, splits[1], checks=2)


def test_bad_input_names_the_parameter(fitted, splits):
    det = fitted["residual"]
    inputs, _ = _inputs(splits[0], splits[0].episode_ids[0])
    with pytest.raises(ValueError, match="missing x_motor_m"):
        det.detect({**inputs, "X": inputs["X"][:, [0, 1, 3, 4, 5, 6, 7]],
                    "channels": tuple(c for c in inputs["channels"] if c != "x_motor_m")})
    with pytest.raises(ValueError, match="sample_period_s"):
        det.reset(inputs["channels"], 2e-3)
    with pytest.raises(ValueError, match="sample_period_s"):
        det.detect({**inputs, "time_s": inputs["time_s"] * 2.0})
    with pytest.raises(ValueError, match="target_false_alarm_rate"):
        Residual(target_false_alarm_rate=1.5).fit(*splits)
    with pytest.raises(ValueError, match="drift"):
        Cusum(drift=-1.0).fit(*splits)
    with pytest.raises(RuntimeError, match="fit"):
        Residual().detect(inputs)


def test_raw_form_works_without_fit(splits):
    train = splits[0]
    det = ResidualRaw()
    assert not hasattr(det, "thresholds_") and det.get_params()["noise_multiple"] == 5.0
    free_run = _episodes_of_class(train, 4)[0]
    inputs, e = _inputs(train, free_run)
    score, alarm, proba = det.detect(inputs)
    assert det.thresholds_.shape == (len(STATISTICS),)
    assert alarm.any() and inputs["time_s"][np.argmax(alarm)] >= e["time_s"][np.argmax(e["fault_active"])]
    assert 1 + int(np.argmax(proba[np.argmax(alarm), 1:])) in (2, 4)       # a deflection signature
    check_causality(det, train, checks=1)


def test_cusum_is_the_lindley_recursion_across_blocks():
    rng = np.random.default_rng(0)
    values = rng.normal(size=(2, 300, 3))
    expected = np.zeros_like(values)
    g = np.zeros((2, 3))
    for k in range(values.shape[1]):
        g = np.maximum(0.0, g + values[:, k] - 0.5)
        expected[:, k] = g
    state = {"sum": np.zeros((2, 3)), "low": np.zeros((2, 3))}
    blocks = [cusum(values[:, a:b], 0.5, state) for a, b in ((0, 1), (1, 120), (120, 300))]
    assert np.allclose(np.concatenate(blocks, axis=1), expected, atol=1e-9)


def test_isolation_signals_a_stalled_motor_as_a_jam_at_once_and_waits_otherwise():
    from detectors.residual import isolate
    m = 12
    ratios = np.zeros((1, m, len(STATISTICS)))
    ratios[0, 4:, 2] = 2.0                             # stuck torque over its threshold from sample 4
    deflection = np.zeros((1, m))
    harder = np.ones((1, m), dtype=bool)
    stalled = np.zeros((1, m), dtype=bool)
    stalled[0, 4:] = True

    def classes(stall):
        state = {"jam_tail": np.full((1, 5 - 1), np.inf), "deflected_samples": np.zeros(1)}
        return isolate(ratios, deflection, deflection, harder, state, 1.25e-3, 1e-3, 5, 100, stall)[0]

    assert classes(stalled).tolist() == [0] * 4 + [1] * 8
    assert classes(None).tolist() == [0] * 8 + [1] * 4   # confirmed after 5 samples in a row
    deflection[0, :] = 2e-3                             # beyond the free-run bound: never a jam
    assert set(classes(stalled).tolist()) == {4}


def test_cusum_threshold_keeps_the_healthy_train_episodes_alarm_share(fitted, splits):
    det = fitted["cusum"]
    train, val = splits
    alarmed = []
    for dataset in (train, val):
        for episode_id in _episodes_of_class(dataset, 0):
            inputs, _ = _inputs(dataset, episode_id)
            alarmed.append(bool(det.detect(inputs)[1].any()))
    assert np.mean(alarmed) <= det.target_false_alarm_rate + 1e-12


def test_excess_torque_in_steady_motion_is_a_jam(fitted, splits):
    import copy
    det = fitted["residual"]
    assert np.isfinite(det.excess_torque_threshold_) and det.excess_torque_threshold_ > 0.0
    train = splits[0]
    omega_col = train.channels.index("omega_motor_rad_s")
    torque_col = train.channels.index("torque_motor_nm")
    for episode_id in _episodes_of_class(train, 0):
        inputs, _ = _inputs(train, episode_id)
        X = inputs["X"]
        half = 0.5 * inputs["time_s"][-1]
        later = inputs["time_s"] >= half
        if det.detect(inputs)[1].any() or np.mean(np.abs(X[later, omega_col]) > 20.0) < 0.5:
            continue                                    # a quiet healthy episode that moves in its second half
        # the motor needs 1.5 thresholds more torque in the direction it turns from then on: a jam's friction
        jammed = X.copy()
        jammed[later, torque_col] += 1.5 * det.excess_torque_threshold_ * np.sign(X[later, omega_col])
        score, alarm, proba = det.detect({**inputs, "X": jammed})
        assert alarm.any() and inputs["time_s"][np.argmax(alarm)] >= half
        assert 1 + int(np.argmax(proba[np.argmax(alarm), 1:])) == 1
        off = copy.deepcopy(det)
        off.steady_torque_fraction = 0.0                # the rule off: the stuck torque alone sees nothing moving
        assert off.detect({**inputs, "X": jammed})[0].max() < score.max()
        break
    else:
        pytest.skip("no quiet healthy episode that moves in its second half in the mini dataset")
