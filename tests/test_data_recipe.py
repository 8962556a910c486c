"""Dataset recipes: the committed recipes load, hash stably, plan their episodes, hold out their shifted
conditions, and reject bad input naming the key path."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ema_env  # noqa: F401  (registers the environments)
from ema_env.data.recipe import SPLITS, Recipe, load_recipe, parse_recipe
from ema_env.faults import FAULT_CLASSES, Wear
from ema_env.params import EMAParams
from ema_env.sensors import MEASURED_CHANNELS

DATASETS = Path(__file__).resolve().parents[1] / "ema_env" / "data" / "recipes"
MINI = DATASETS / "ema-fdi-mini.toml"
V0 = DATASETS / "ema-fdi-v0.toml"
PARAMS = EMAParams.paper()


@pytest.fixture(scope="module")
def mini() -> Recipe:
    return load_recipe(MINI)


@pytest.fixture(scope="module")
def v0() -> Recipe:
    return load_recipe(V0)


def _raw(**changes) -> dict:
    """A small valid recipe as parsed TOML, with top-level ``changes``."""
    data = {
        "name": "trial", "description": "a trial recipe", "root_seed": 7, "duration_s": 1.0,
        "conditions": {"ambient_temperature_degc": [-40, 50]},
        "mission": {"kinds": ["steps", "sine"]},
        "faults": {"wear_backlash_m": [1e-4, 6e-4]},
        "splits": {"train": {"episodes": 10}, "val": {"episodes": 5}, "test": {"episodes": 5},
                   "test_shift": {"episodes": 5, "conditions": {"ambient_temperature_degc": [50, 70]}}},
    }
    data.update(changes)
    return data


# ---- the committed recipes ----

@pytest.mark.parametrize("path", [MINI, V0], ids=["mini", "v0"])
def test_committed_recipes_load_with_a_stable_hash(path):
    a, b = load_recipe(path), load_recipe(path)
    assert a == b and a.hash == b.hash and len(a.hash) == 64 and int(a.hash, 16) >= 0
    assert a.name == path.stem
    assert tuple(s.name for s in a.splits) == SPLITS
    assert a.channels == MEASURED_CHANNELS and a.sample_period_s == 1e-3
    assert any(s.held_out for s in a.splits if s.name == "test_shift")
    assert not any(s.held_out for s in a.splits if s.name != "test_shift")


def test_the_mini_recipe_is_small_and_stores_twins(mini):
    assert mini.healthy_twins and mini.balance == "classes" and mini.duration_s <= 2.0
    assert sum(s.episodes for s in mini.splits) <= 60
    assert mini.split("test_shift").held_out == {"conditions.ambient_temperature_degc": (50.0, 70.0)}
    assert mini.conditions.ambient_temperature_degc == (-40.0, 50.0)


def test_the_v0_recipe_has_hundreds_of_episodes_per_class(v0):
    assert v0.balance == "classes" and v0.classes == (0, 1, 2, 3, 4) and not v0.healthy_twins
    per_class = {name: sum(v0.class_counts(s)[name] for s in SPLITS) for name in FAULT_CLASSES}
    assert set(per_class.values()) == {340}
    held = v0.split("test_shift").held_out
    assert held["conditions.ambient_temperature_degc"] == (50.0, 70.0)
    assert held["faults.wear_backlash_m"] == (4e-5, 1e-4) and held["mission.kinds"] == ("chirp",)
    assert held["mission.aero_stiffness_n_per_m"] == (2e5, 4e5)


def test_to_dict_round_trips_through_parse_recipe(mini, v0):
    for recipe in (mini, v0):
        data = json.loads(json.dumps(recipe.to_dict()))
        again = parse_recipe(data)
        assert again == recipe and again.hash == recipe.hash and again.to_dict() == recipe.to_dict()
    assert list(mini.to_dict()) == ["name", "description", "root_seed", "duration_s", "sample_period_s", "channels",
                                    "healthy_twins", "shard_episodes", "balance", "detectability", "mission",
                                    "faults", "conditions", "sensors", "splits"]


def test_defaults_are_filled_in_and_integers_read_as_floats():
    explicit = _raw(conditions={"ambient_temperature_degc": [-40.0, 50.0]}, duration_s=1,
                    sample_period_s=0.001, channels=list(MEASURED_CHANNELS), healthy_twins=False,
                    shard_episodes=16, balance="classes",
                    detectability={"noise_multiple": 4.0, "sustain_samples": 10})
    assert parse_recipe(_raw()).hash == parse_recipe(explicit).hash


MUTATIONS = {
    "name": lambda d: d.update(name="other"),
    "description": lambda d: d.update(description="another text"),
    "root_seed": lambda d: d.update(root_seed=d["root_seed"] + 1),
    "duration_s": lambda d: d.update(duration_s=d["duration_s"] * 2),
    "sample_period_s": lambda d: d.update(sample_period_s=d["sample_period_s"] / 2),
    "channels": lambda d: d.update(channels=d["channels"][:-1]),
    "healthy_twins": lambda d: d.update(healthy_twins=not d["healthy_twins"]),
    "shard_episodes": lambda d: d.update(shard_episodes=d["shard_episodes"] + 1),
    "balance": lambda d: d.update(balance="distribution"),
    "detectability.noise_multiple": lambda d: d["detectability"].update(noise_multiple=3.0),
    "detectability.sustain_samples": lambda d: d["detectability"].update(sustain_samples=11),
    "mission.amplitude_m": lambda d: d["mission"].update(amplitude_m=[0.005, 0.03]),
    "faults.cooling_factor": lambda d: d["faults"].update(cooling_factor=[0.0, 0.2]),
    "conditions.friction_tolerance": lambda d: d["conditions"].update(friction_tolerance=0.1),
    "sensors.noise_std.x_surface_m": lambda d: d["sensors"]["noise_std"].update(x_surface_m=1e-5),
    "splits.val.episodes": lambda d: d["splits"]["val"].update(episodes=6),
    "splits.test_shift.conditions": lambda d: d["splits"]["test_shift"]["conditions"].update(
        ambient_temperature_degc=[55.0, 70.0]),
}


@pytest.mark.parametrize("key", sorted(MUTATIONS))
def test_the_hash_changes_with_any_value(mini, key):
    data = copy.deepcopy(mini.to_dict())
    MUTATIONS[key](data)
    assert parse_recipe(data).hash != mini.hash


# ---- seeds and plans ----

def test_episode_seeds_are_deterministic_distinct_and_depend_on_root_split_index_only(v0):
    seeds = [v0.episode_seed(s, k) for s in SPLITS for k in range(v0.split(s).episodes)]
    assert len(set(seeds)) == len(seeds) and all(0 <= s < 2**63 for s in seeds)
    assert seeds == [p.episode_seed for s in SPLITS for p in v0.plan(s)]
    assert v0.episode_seed("test", 3) == int(np.random.SeedSequence([v0.root_seed, 2, 3]).generate_state(
        1, np.uint64)[0] >> np.uint64(1))
    data = v0.to_dict()
    data.update(duration_s=2.0, description="changed")
    data["conditions"]["friction_tolerance"] = 0.1
    other = parse_recipe(data)
    assert other.hash != v0.hash and other.episode_seed("val", 7) == v0.episode_seed("val", 7)
    data["root_seed"] += 1
    assert parse_recipe(data).episode_seed("val", 7) != v0.episode_seed("val", 7)
    assert v0.episode_seed("test", 0) != v0.episode_seed("test_shift", 0)


def test_plans_have_global_ids_and_the_right_counts(v0, mini):
    for recipe in (v0, mini):
        plans = {s: recipe.plan(s) for s in SPLITS}
        ids = [p.episode_id for s in SPLITS for p in plans[s]]
        assert ids == list(range(sum(spec.episodes for spec in recipe.splits)))
        for spec in recipe.splits:
            assert len(plans[spec.name]) == spec.episodes
            assert [p.index for p in plans[spec.name]] == list(range(spec.episodes))
            assert all(p.split == spec.name for p in plans[spec.name])
    assert v0.plan("val")[0].episode_id == 750 and v0.plan("test_shift")[-1].episode_id == 1699


def test_classes_balance_gives_exact_per_class_counts(v0, mini):
    for recipe in (v0, mini):
        for split in SPLITS:
            plan = recipe.plan(split)
            assert [p.class_id for p in plan] == [k % 5 for k in range(len(plan))]
            counts = recipe.class_counts(split)
            assert list(counts) == list(FAULT_CLASSES) and sum(counts.values()) == len(plan)
            assert len(set(counts.values())) == 1
    odd = parse_recipe(_raw(faults={"class_weights": [1, 0, 2, 0], "wear_backlash_m": [1e-4, 6e-4]}))
    assert odd.classes == (0, 1, 3)
    assert odd.class_counts("train") == {"healthy": 4, "jam": 3, "cooling_loss": 3}


def test_distribution_balance_leaves_the_class_to_the_fault_distribution():
    recipe = parse_recipe(_raw(balance="distribution"))
    assert all(p.class_id is None for p in recipe.plan("train"))
    with pytest.raises(ValueError, match="balance"):
        recipe.class_counts("train")


def test_with_episodes_keeps_the_seeds_of_the_kept_indices(v0):
    small = v0.with_episodes(12)
    assert [s.episodes for s in small.splits] == [12, 12, 12, 12] and small.hash != v0.hash
    for split in SPLITS:
        assert [p.episode_seed for p in small.plan(split)] == [p.episode_seed for p in v0.plan(split)[:12]]
        assert [p.class_id for p in small.plan(split)] == [p.class_id for p in v0.plan(split)[:12]]
    assert small.plan("val")[0].episode_id == 12
    assert [s.episodes for s in parse_recipe(_raw()).with_episodes(7).splits] == [7, 5, 5, 5]


# ---- distributions ----

def test_class_conditioning_fixes_the_fault_class(mini):
    for class_id in range(5):
        dist = mini.distribution("train", class_id)
        for seed in range(20):
            assert dist.sample(seed, mini.duration_s, PARAMS).fault_class_id == class_id
    with pytest.raises(ValueError, match="class_id"):
        mini.distribution("train", 5)
    with pytest.raises(ValueError, match="split"):
        mini.distribution("bogus")


def test_test_shift_samples_only_held_out_conditions_and_the_base_never_does(v0):
    n = 300
    for split in SPLITS:
        shifted = split == "test_shift"
        ambient, kinds, backlash, aero = [], set(), [], []
        for k in range(n):
            seed = v0.episode_seed(split, k)
            ep = v0.distribution(split, 2 if k % 2 else None).sample(seed, v0.duration_s, PARAMS)
            ambient.append(ep.ambient_temperature_degc)
            kinds.add(ep.mission.kind)
            aero.append(ep.mission.air_load.stiffness_n_per_m)
            if isinstance(ep.fault, Wear):
                backlash.append(ep.fault.backlash_m)
        ambient, backlash, aero = np.array(ambient), np.array(backlash), np.array(aero)
        assert len(backlash) >= n // 2
        if shifted:
            assert np.all((ambient >= 50.0) & (ambient <= 70.0)) and kinds == {"chirp"}
            assert np.all((backlash >= 4e-5) & (backlash <= 1e-4))
            assert np.all((aero >= 2e5) & (aero <= 4e5))
        else:
            assert np.all((ambient >= -40.0) & (ambient < 50.0)) and "chirp" not in kinds and len(kinds) == 5
            assert np.all((backlash >= 1e-4) & (backlash < 6e-4))
            assert np.all((aero >= 0.0) & (aero <= 2e5))


def test_env_kwargs_build_an_env_whose_episodes_are_the_recipe_s(mini):
    kwargs = mini.env_kwargs("train", 2)
    assert set(kwargs) == {"duration_s", "sample_period_s", "mission", "faults", "conditions", "sensors"}
    env = gym.make("ema_env/FaultDetection-v0", **kwargs)
    try:
        for k in (0, 1):
            seed = mini.episode_seed("train", k)
            env.reset(options={"episode_seed": seed})
            got = env.unwrapped.episode
            want = mini.distribution("train", 2).sample(seed, mini.duration_s, PARAMS)
            assert got.fault == want.fault and got.fault_class_id == 2
            assert got.mission.kind == want.mission.kind
            assert got.ambient_temperature_degc == want.ambient_temperature_degc
            assert got.initial_temperature_degc == want.initial_temperature_degc
            assert got.params == want.params
    finally:
        env.close()


# ---- bad input ----

def _set(path: str, value):
    """A change of ``_raw()`` setting the key ``path`` (dotted) to ``value``."""
    def change(data: dict) -> None:
        *parents, last = path.split(".")
        node = data
        for key in parents:
            node = node.setdefault(key, {})
        node[last] = value
    return change


def _delete(path: str):
    def change(data: dict) -> None:
        *parents, last = path.split(".")
        node = data
        for key in parents:
            node = node[key]
        del node[last]
    return change


BAD = [
    ("bogus", _set("bogus", 1)),
    ("name", _set("name", "Has Spaces")),
    ("description", _delete("description")),
    ("root_seed", _set("root_seed", -1)),
    ("root_seed", _set("root_seed", 2**63)),
    ("root_seed", _set("root_seed", "seven")),
    ("duration_s", _set("duration_s", 0.0)),
    ("duration_s", _set("duration_s", 1.0005)),
    ("sample_period_s", _set("sample_period_s", "fast")),
    ("healthy_twins", _set("healthy_twins", 1)),
    ("shard_episodes", _set("shard_episodes", 0)),
    ("balance", _set("balance", "random")),
    ("channels", _set("channels", [])),
    ("channels[1]", _set("channels", ["x_surface_m", "force_transmitted_n"])),
    ("channels", _set("channels", ["x_surface_m", "x_surface_m"])),
    ("detectability.noise_multiple", _set("detectability.noise_multiple", 0.0)),
    ("detectability.sustain_samples", _set("detectability.sustain_samples", 2.5)),
    ("detectability.bogus", _set("detectability.bogus", 1)),
    ("mission.bogus", _set("mission.bogus", 1)),
    ("mission.kinds", _set("mission.kinds", ["loops"])),
    ("mission", _set("mission.amplitude_m", [0.005, 0.2])),
    ("faults.fault_probability", _set("faults.fault_probability", 1.5)),
    ("faults.class_weights", _set("faults.class_weights", [1, 1, 1])),
    ("conditions.ambient_temperature_degc", _set("conditions.ambient_temperature_degc", [60.0, 50.0])),
    ("conditions.friction_tolerance", _set("conditions.friction_tolerance", "high")),
    ("sensors.bogus", _set("sensors.bogus", {})),
    ("sensors.noise_std.force_n", _set("sensors.noise_std", {"force_n": 1.0})),
    ("sensors.resolution.x_surface_m", _set("sensors.resolution", {"x_surface_m": -1.0})),
    ("splits.val", _delete("splits.val")),
    ("splits.extra", _set("splits.extra", {"episodes": 1})),
    ("splits.train.episodes", _set("splits.train.episodes", -1)),
    ("splits.test.episodes", _set("splits.test.episodes", 2.0)),
    ("splits.val.episodes", _set("splits.val", {})),
    ("splits.train.bogus", _set("splits.train.bogus", 1)),
    ("splits.train.conditions", _set("splits.train.conditions", {"ambient_temperature_degc": [50, 70]})),
    ("splits.val.mission", _set("splits.val.mission", {"kinds": ["chirp"]})),
    ("splits.test_shift.conditions.bogus", _set("splits.test_shift.conditions.bogus", 1)),
    ("splits.test_shift.sensors", _set("splits.test_shift.sensors", {})),
    ("splits.test_shift.conditions.ambient_temperature_degc",
     _set("splits.test_shift.conditions.ambient_temperature_degc", [45.0, 70.0])),
    ("splits.test_shift.conditions.ambient_temperature_degc",
     _set("splits.test_shift.conditions.ambient_temperature_degc", [-50.0, 60.0])),
    ("splits.test_shift.conditions.ambient_temperature_degc",
     _set("splits.test_shift.conditions.ambient_temperature_degc", [0.0, 0.0])),
    ("splits.test_shift.conditions.ambient_temperature_degc",
     _set("splits.test_shift.conditions.ambient_temperature_degc", [80.0, 70.0])),
    ("splits.test_shift.faults.wear_backlash_m", _set("splits.test_shift.faults.wear_backlash_m", [5e-4, 1e-3])),
    ("splits.test_shift.mission.kinds", _set("splits.test_shift.mission.kinds", ["chirp", "sine"])),
    ("splits.test_shift.conditions.friction_tolerance",
     _set("splits.test_shift.conditions.friction_tolerance", 0.3)),
    ("splits.test_shift.faults.fault_probability", _set("splits.test_shift.faults.fault_probability", 1.0)),
    ("splits.test_shift", _set("splits.test_shift", {"episodes": 5})),
]


@pytest.mark.parametrize("path,change", BAD, ids=[f"{i}-{p}" for i, (p, _) in enumerate(BAD)])
def test_bad_input_is_a_value_error_naming_the_key_path(path, change):
    data = _raw()
    data["sensors"] = {}
    change(data)
    with pytest.raises(ValueError) as info:
        parse_recipe(data, source="trial.toml")
    message = str(info.value)
    assert message.startswith("trial.toml: ") and path in message, message


def test_an_overlap_names_both_ranges():
    data = _raw()
    data["splits"]["test_shift"]["conditions"]["ambient_temperature_degc"] = [45.0, 70.0]
    with pytest.raises(ValueError, match=r"\[45\.0, 70\.0\].*\[-40\.0, 50\.0\]"):
        parse_recipe(data)


def test_touching_held_out_ranges_are_allowed():
    data = _raw()
    data["splits"]["test_shift"]["faults"] = {"wear_backlash_m": [6e-4, 1e-3]}
    data["splits"]["test_shift"]["conditions"]["ambient_temperature_degc"] = [-60.0, -40.0]
    held = parse_recipe(data).split("test_shift").held_out
    assert held == {"faults.wear_backlash_m": (6e-4, 1e-3), "conditions.ambient_temperature_degc": (-60.0, -40.0)}


def test_load_recipe_names_the_file_when_missing_or_not_toml(tmp_path):
    missing = tmp_path / "none.toml"
    with pytest.raises(ValueError, match="none.toml"):
        load_recipe(missing)
    broken = tmp_path / "broken.toml"
    broken.write_text('name = "x\n')
    with pytest.raises(ValueError, match="broken.toml"):
        load_recipe(broken)
    bad = tmp_path / "bad.toml"
    bad.write_text(MINI.read_text().replace("shard_episodes = 5", "shard_episodes = -5"))
    with pytest.raises(ValueError, match=r"bad\.toml: shard_episodes"):
        load_recipe(bad)
