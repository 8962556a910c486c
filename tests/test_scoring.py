"""The scoring protocol on hand-made alarm sequences with known answers."""

import math

import numpy as np
import pytest

from ema_env.scoring import PROFILES, Protocol, aggregate, evaluate_episode

P = PROFILES["standard"]
T = np.arange(0, 10.0, 0.01)                       # a 10 s episode at 100 Hz
ONSET = 4.0


def _alarm(*intervals):
    a = np.zeros(T.size, dtype=bool)
    for t0, t1 in intervals:
        a[(T >= t0 - 1e-9) & (T < t1 - 1e-9)] = True
    return a


def _cls(alarm, c):
    return np.where(alarm, c, 0)


def test_no_fault_and_no_alarm_is_nothing():
    r = evaluate_episode(T, _alarm(), _cls(_alarm(), 0), 0, math.inf, P)
    assert r.false_alarms == 0 and r.credit == 0.0 and math.isnan(r.first_alarm_s) and not r.faulty
    assert r.healthy_time_s == pytest.approx(10.0)


def test_alarm_exactly_at_the_onset_earns_full_credit():
    a = _alarm((ONSET, 10.0))
    r = evaluate_episode(T, a, _cls(a, 2), 2, ONSET, P)
    assert r.delay_s == pytest.approx(0.0, abs=1e-9) and r.credit == 1.0 and r.false_alarms == 0
    assert r.healthy_time_s == pytest.approx(ONSET)


def test_credit_decays_linearly_to_the_latest_useful_time():
    assert P.credit(P.grace_s, True) == 1.0 and P.credit(P.latest_s, True) == 0.0
    assert P.credit(P.grace_s + 0.5 * (P.latest_s - P.grace_s), True) == pytest.approx(0.5)
    assert P.credit(0.5 * P.grace_s, False) == P.isolation_factor
    for delay in (0.05, 1.0, P.latest_s + 0.01):
        a = _alarm((ONSET + delay, 10.0))
        r = evaluate_episode(T, a, _cls(a, 1), 1, ONSET, P)
        assert r.delay_s == pytest.approx(delay, abs=0.011)          # the first alarmed sample of the grid
        assert r.credit == pytest.approx(P.credit(r.delay_s, True))


def test_an_alarm_before_the_onset_is_a_false_alarm_and_detects_nothing():
    a = _alarm((ONSET - 0.5, 10.0))                # raised before the onset and held through it
    r = evaluate_episode(T, a, _cls(a, 1), 1, ONSET, P)
    assert r.false_alarms == 1 and r.credit == 0.0 and not r.detected


def test_a_fault_never_detected_earns_nothing():
    r = evaluate_episode(T, _alarm(), _cls(_alarm(), 0), 3, ONSET, P)
    assert r.credit == 0.0 and not r.detected and r.false_alarms == 0


def test_the_class_at_first_alarm_counts_even_if_it_is_corrected_later():
    a = _alarm((ONSET + 0.01, 10.0))
    cls = np.where(T < ONSET + 0.5, 2, 1) * a      # wrong class first, then the right one
    r = evaluate_episode(T, a, cls, 1, ONSET, P)
    assert r.class_at_first_alarm == 2 and r.credit == pytest.approx(P.isolation_factor)


def test_a_continuous_alarm_counts_once_per_cooldown():
    a = _alarm((0.0, 10.0))
    healthy = evaluate_episode(T, a, _cls(a, 1), 0, math.inf, P)
    assert healthy.false_alarms == 1 + int(10.0 // P.cooldown_s)
    faulty = evaluate_episode(T, a, _cls(a, 1), 1, ONSET, P)
    assert faulty.false_alarms == 1 + int(ONSET // P.cooldown_s) and faulty.credit == 0.0
    short = _alarm((1.0, 1.05), (2.0, 2.05))       # two short alarms: two false alarms
    assert evaluate_episode(T, short, _cls(short, 1), 0, math.inf, P).false_alarms == 2


def _set(detector):
    """A split of 4 faulty episodes (classes 1-4, onset 4 s) and 2 healthy ones, through ``detector``."""
    out = []
    for k, c in enumerate([1, 2, 3, 4, 0, 0]):
        onset = ONSET if c else math.inf
        alarm, cls = detector(c, onset)
        out.append(evaluate_episode(T, alarm, cls, c, onset, P, episode_id=k))
    return out


def test_never_scores_0_oracle_100_and_always_far_below_0():
    never = aggregate(_set(lambda c, onset: (_alarm(), _cls(_alarm(), 0))), P, 5, bootstrap=0)
    oracle = aggregate(_set(lambda c, onset: ((a := _alarm((onset, 10.0)) if c else _alarm()), _cls(a, c))), P, 5,
                       bootstrap=0)
    always = aggregate(_set(lambda c, onset: (_alarm((0.0, 10.0)), _cls(_alarm((0.0, 10.0)), 1))), P, 5,
                       bootstrap=0)
    assert never["score"] == 0.0 and never["event_recall"] == 0.0 and never["false_alarms"] == 0
    assert oracle["score"] == pytest.approx(100.0) and oracle["event_recall"] == 1.0
    assert oracle["isolation_accuracy_at_first_alarm"] == 1.0 and oracle["delay_median_s"] == pytest.approx(0.0)
    assert always["score"] < -100.0 and always["healthy_episodes_with_alarm"] == 1.0
    assert oracle["confusion_at_first_alarm"][3][3] == 1 and never["confusion_at_first_alarm"][3][0] == 1


def test_censored_delay_counts_a_miss_as_the_latest_time():
    def half(c, onset):                            # detects classes 1-2 after 0.1 s, misses 3-4
        a = _alarm((onset + 0.1, 10.0)) if c in (1, 2) else _alarm()
        return a, _cls(a, c)
    report = aggregate(_set(half), P, 5, bootstrap=0)
    assert report["event_recall"] == 0.5
    assert report["delay_censored_mean_s"] == pytest.approx((0.1 + 0.1 + 2 * P.latest_s) / 4)
    assert report["delay_median_s"] == pytest.approx(0.1)
    assert report["false_alarms_per_hour"] == 0.0


def test_the_bootstrap_interval_holds_the_score_and_is_reproducible():
    def half(c, onset):
        a = _alarm((onset + 0.1, 10.0)) if c in (1, 2) else _alarm((1.0, 1.05))
        return a, _cls(a, c)
    results = _set(half)
    one = aggregate(results, P, 5, bootstrap=400, seed=3)
    two = aggregate(results, P, 5, bootstrap=400, seed=3)
    lo, hi = one["score_ci95"]
    assert one["score_ci95"] == two["score_ci95"] and lo <= one["score"] <= hi and lo < hi


@pytest.mark.parametrize("kwargs", [{"grace_s": 3.0, "latest_s": 2.0}, {"isolation_factor": 1.0},
                                    {"cooldown_s": 0.0}, {"false_alarm_weight": float("nan")}])
def test_bad_protocol_constants_are_refused(kwargs):
    with pytest.raises(ValueError, match="Protocol"):
        Protocol(**kwargs)


def test_bad_detector_output_shapes_are_refused():
    with pytest.raises(ValueError, match="same length"):
        evaluate_episode(T, np.zeros(3, dtype=bool), np.zeros(3), 0, math.inf, P)


def test_sample_rates_latest_class_true_class_probability_and_detectability_delay():
    a = _alarm((2.0, 2.5), (4.2, 10.0))                  # 0.5 s before the onset, then from 4.2 s
    cls = np.where(T < 5.0, 2, 1) * a                    # wrong class at first alarm, right one at the latest time
    proba = np.zeros((T.size, 5))
    proba[np.arange(T.size), cls] = 1.0
    r = evaluate_episode(T, a, cls, 1, ONSET, P, detectable_from_s=4.1, proba=proba, severity=0.4,
                         ambient_temperature_degc=12.0)
    assert r.fault_samples == 600 and r.fault_alarm_samples == 580
    assert r.healthy_samples == 400 and r.healthy_alarm_samples == 50
    assert r.delay_s == pytest.approx(0.2) and r.delay_from_detectable_s == pytest.approx(0.1)
    assert r.class_at_first_alarm == 2 and r.class_at_latest == 1
    assert r.true_class_probability == pytest.approx(500 / 600)       # class 1 from 5.0 s on
    # sample cost (as the environment's): 50 false-alarm samples, 20 missed, 80 wrong class, over 999 samples
    assert r.cost_samples == 999
    assert r.cost_sum == pytest.approx(50 * P.false_alarm_cost + 20 * P.missed_detection_cost
                                       + 80 * P.wrong_isolation_cost)
    report = aggregate([r, evaluate_episode(T, _alarm(), _cls(_alarm(), 0), 0, math.inf, P)], P, bootstrap=0)
    assert report["detection_rate"] == pytest.approx(580 / 600)
    assert report["missed_detection_rate"] == pytest.approx(20 / 600)
    assert report["false_alarm_rate"] == pytest.approx(50 / 1400)
    assert report["isolation_accuracy_at_first_alarm"] == 0.0 and report["isolation_accuracy_at_latest"] == 1.0
    assert report["delay_from_detectable_median_s"] == pytest.approx(0.1)


def test_average_precision_on_known_rankings():
    from ema_env.scoring import average_precision
    assert average_precision(np.array([3.0, 2.0, 1.0, 0.0]), np.array([1, 1, 0, 0], bool)) == pytest.approx(1.0)
    # positives ranked 1st and 3rd: AP = (1/2)(1/1) + (1/2)(2/3)
    assert average_precision(np.array([3.0, 2.0, 1.0, 0.0]), np.array([1, 0, 1, 0], bool)) == pytest.approx(5 / 6)
    # a constant score is one threshold: AP = the share of positives
    assert average_precision(np.zeros(8), np.arange(8) < 2) == pytest.approx(0.25)
    assert math.isnan(average_precision(np.arange(3.0), np.zeros(3, bool)))


def test_breakdowns_put_each_episode_in_its_bins_with_intervals():
    results = []
    for k in range(20):
        c = 1 + k % 4
        a = _alarm((ONSET + 0.01 * k, 10.0))
        results.append(evaluate_episode(T, a, _cls(a, c), c, ONSET, P, episode_id=k,
                                        detectable_from_s=ONSET + (0.01 if k < 10 else 1.0), severity=k / 20,
                                        ambient_temperature_degc=-30.0 + 5.0 * k))
    results += [evaluate_episode(T, _alarm(), _cls(_alarm(), 0), 0, math.inf, P, episode_id=99,
                                 ambient_temperature_degc=60.0)]
    bins = aggregate(results, P, bootstrap=200, seed=1)["bins"]
    assert {k: v["episodes"] for k, v in bins["fault_class"].items()} == {"healthy": 1, "jam": 5, "wear": 5,
                                                                          "cooling_loss": 5, "free_run": 5}
    assert {k: v["episodes"] for k, v in bins["detectability"].items()} == {"within 50 ms": 10, "0.5 to 2 s": 10}
    assert sum(v["episodes"] for v in bins["severity"].values()) == 20
    assert sum(v["episodes"] for v in bins["ambient_temperature_degc"].values()) == 21
    jam = bins["fault_class"]["jam"]
    assert jam["event_recall"] == 1.0 and jam["score_ci95"][0] <= jam["score"] <= jam["score_ci95"][1]
    assert math.isnan(bins["fault_class"]["healthy"]["score"])


def test_a_split_without_a_faulty_episode_has_no_score_but_counts_its_false_alarms():
    results = [evaluate_episode(T, _alarm((1.0, 1.5)), _cls(_alarm((1.0, 1.5)), 2), 0, math.inf, P, episode_id=0),
               evaluate_episode(T, _alarm(), _cls(_alarm(), 0), 0, math.inf, P, episode_id=1)]
    report = aggregate(results, P, bootstrap=100)
    assert math.isnan(report["score"]) and "score_ci95" not in report
    assert report["false_alarms"] == 1 and report["healthy_episodes_with_alarm"] == 0.5
    assert report["false_alarms_per_hour"] == pytest.approx(1 / (20.0 / 3600.0))
    assert math.isnan(report["event_recall"]) and math.isnan(report["detection_rate"])
    assert report["false_alarm_rate"] == pytest.approx(50 / 2000)
