"""Dataset recipes: a TOML file that fixes every episode of a dataset, and the plan of its episodes.

A dataset episode is an environment episode. Episode ``k`` of split ``s`` is
``recipe.distribution(s, class_id).sample(recipe.episode_seed(s, k), recipe.duration_s, params)`` with the
paper's nominal parameters (`ema_env.EMAParams.paper`), simulated as ``ema_env/FaultDetection-v0`` runs it
when built with ``gymnasium.make("ema_env/FaultDetection-v0", **recipe.env_kwargs(s, class_id))`` and reset
with ``options={"episode_seed": recipe.episode_seed(s, k)}``.

Format (all times in s, temperatures in °C, lengths in m)::

    name = "ema-fdi-mini"          # required, [a-z0-9-]+
    description = "..."            # required
    root_seed = 20261216           # required, int in [0, 2**63)
    duration_s = 2.0               # required, episode duration [s] > 0, a whole number of sample periods
    sample_period_s = 0.001        # sample period of the sensors [s], in (0, 1]
    channels = [...]               # stored measured channels (default: all of ema_env.sensors.MEASURED_CHANNELS)
    healthy_twins = false          # also store the healthy twin of each faulty episode
    shard_episodes = 16            # episodes per shard, int >= 1
    balance = "classes"            # or "distribution"
    [detectability]                # noise_multiple = 4.0 (> 0), sustain_samples = 10 (int >= 1)
    [mission]                      # fields of ema_env.missions.MissionDistribution
    [faults]                       # fields of ema_env.faults.FaultDistribution
    [conditions]                   # fields of ema_env.envs.scenario.ConditionsDistribution
    [sensors]                      # noise_std = {channel = σ}, resolution = {channel = q} (SensorModel)
    [splits.train]                 # episodes = n (int >= 0) for each of train, val, test, test_shift
    [splits.test_shift.conditions] # held-out conditions (test_shift only), e.g. ambient_temperature_degc = [50, 70]

Balance: with ``"classes"``, episode ``k`` of a split has class ``classes[k mod len(classes)]``, ``classes``
being healthy (0) followed by the fault classes of nonzero ``faults.class_weights`` in
`ema_env.faults.FAULT_CLASSES` order, and its fault distribution is conditioned on that class (healthy:
``fault_probability`` 0; fault class c: ``fault_probability`` 1 and ``class_weights`` one-hot on c), so
``faults.fault_probability`` plays no part. With ``"distribution"`` the fault distribution draws the class.

Held-out conditions: ``splits.test_shift`` may override, for that split only, range fields ((low, high)
pairs) of ``mission``, ``faults`` and ``conditions``, and ``mission.kinds``. Each held-out range must not
overlap the base range of the same field (touching endpoints allowed) and held-out kinds must be disjoint
from the base kinds, and a recipe must hold at least one held-out condition. Since the train, val and test
splits draw from the base distribution only and test_shift draws every held-out field from its held-out
range, test_shift holds only held-out conditions and the other splits none. A held-out ``mission.kinds``
draws its kinds uniformly (``mission.kind_weights`` applies to the base kinds only).

Seeds: `Recipe.episode_seed` depends on the root seed, the split and the episode index only, so that
changing any other value of the recipe (or the number of episodes, `Recipe.with_episodes`) keeps the
episodes' seeds.

Any bad value raises ValueError naming the recipe's source, the key path and what is allowed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import sys
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ema_env.envs.fault_detection import fault_detection_config
from ema_env.envs.scenario import ConditionsDistribution, EpisodeDistribution
from ema_env.faults import FAULT_CLASSES, FaultDistribution
from ema_env.missions import MissionDistribution
from ema_env.sensors import MEASURED_CHANNELS, SensorModel

__all__ = ["SPLITS", "BALANCES", "SplitSpec", "PlannedEpisode", "Recipe", "parse_recipe", "load_recipe", "RECIPES_DIR",
           "builtin_recipes", "recipe_path"]

#: The recipes that ship with the package (``ema-fdi-mini``, ``ema-fdi-v0``), one TOML file each.
RECIPES_DIR = Path(__file__).resolve().parent / "recipes"


def builtin_recipes() -> tuple[str, ...]:
    """Names of the recipes that ship with the package."""
    return tuple(sorted(p.stem for p in RECIPES_DIR.glob("*.toml")))


def recipe_path(spec: str | os.PathLike) -> Path:
    """The recipe file ``spec`` names: a path to a TOML file, or the name of a built-in recipe
    (`builtin_recipes`). ValueError naming the spec and the built-in names otherwise."""
    path = Path(spec)
    if path.is_file():
        return path
    builtin = RECIPES_DIR / f"{path.name}.toml"
    if path.suffix == "" and len(path.parts) == 1 and builtin.is_file():
        return builtin
    raise ValueError(f"{os.fspath(spec)}: no such recipe file, and not a built-in recipe "
                     f"({', '.join(builtin_recipes())})")

#: Splits of every dataset, in the order of their global episode ids.
SPLITS = ("train", "val", "test", "test_shift")
#: Ways of choosing each episode's fault class (see the module docstring).
BALANCES = ("classes", "distribution")
#: The split that holds the held-out conditions.
SHIFT_SPLIT = "test_shift"

#: Distribution sections of a recipe: section name -> dataclass.
_SECTIONS: dict[str, type] = {"mission": MissionDistribution, "faults": FaultDistribution,
                              "conditions": ConditionsDistribution}
_TOP_KEYS = ("name", "description", "root_seed", "duration_s", "sample_period_s", "channels", "healthy_twins",
             "shard_episodes", "balance", "detectability", "mission", "faults", "conditions", "sensors", "splits")
_REQUIRED_KEYS = ("name", "description", "root_seed", "duration_s", "splits")
_DETECTABILITY_KEYS = ("noise_multiple", "sustain_samples")
_SENSOR_KEYS = ("noise_std", "resolution")
_NAME_PATTERN = re.compile(r"[a-z0-9-]+")


@dataclass(frozen=True)
class SplitSpec:
    """One split: its name, number of episodes and held-out overrides (``"section.field"`` -> value, e.g.
    ``{"conditions.ambient_temperature_degc": (50.0, 70.0), "mission.kinds": ("chirp",)}``; empty except
    for test_shift)."""

    name: str
    episodes: int
    held_out: Mapping[str, Any] = dataclasses.field(default_factory=lambda: types.MappingProxyType({}))


@dataclass(frozen=True)
class PlannedEpisode:
    """One episode of a dataset: its global id, split, index within the split, episode seed and class id
    (`ema_env.faults.FAULT_CLASSES`; ``None`` when the fault distribution draws it)."""

    episode_id: int
    split: str
    index: int
    episode_seed: int
    class_id: int | None


def _jsonable(value: Any) -> Any:
    if isinstance(value, (tuple, list)):
        return [_jsonable(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    return value


def _fields(cls: type) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(cls) if f.init]


def _range_fields(cls: type) -> tuple[str, ...]:
    """The fields of ``cls`` that are a (low, high) range."""
    return tuple(f.name for f in _fields(cls) if str(f.type) == "tuple[float, float]")


def _held_out_fields(section: str) -> tuple[str, ...]:
    fields = _range_fields(_SECTIONS[section])
    return ("kinds",) + fields if section == "mission" else fields


@dataclass(frozen=True)
class Recipe:
    """A parsed, validated dataset recipe (build it with `parse_recipe` or `load_recipe`)."""

    name: str
    description: str
    root_seed: int
    duration_s: float
    """Episode duration [s]."""
    sample_period_s: float
    """Sensor sample period [s]."""
    channels: tuple[str, ...]
    """Stored measured channels (`ema_env.sensors.MEASURED_CHANNELS`)."""
    healthy_twins: bool
    shard_episodes: int
    balance: str
    detectability_noise_multiple: float
    """A channel differs from the healthy twin when |faulty − twin| exceeds this many noise stds [-]."""
    detectability_sustain_samples: int
    """... for this many consecutive samples."""
    splits: tuple[SplitSpec, ...]
    mission: MissionDistribution
    faults: FaultDistribution
    conditions: ConditionsDistribution
    sensors: SensorModel

    # ---- identity ----

    def to_dict(self) -> dict[str, Any]:
        """The normalised recipe: every field with its resolved value (defaults filled in), JSON-able
        (tuples as lists), in a stable key order; `parse_recipe` turns it back into this recipe."""
        splits: dict[str, Any] = {}
        for spec in self.splits:
            entry: dict[str, Any] = {"episodes": spec.episodes}
            for key, value in spec.held_out.items():
                section, field = key.split(".")
                entry.setdefault(section, {})[field] = _jsonable(value)
            splits[spec.name] = entry
        return {
            "name": self.name, "description": self.description, "root_seed": self.root_seed,
            "duration_s": self.duration_s, "sample_period_s": self.sample_period_s,
            "channels": list(self.channels), "healthy_twins": self.healthy_twins,
            "shard_episodes": self.shard_episodes, "balance": self.balance,
            "detectability": {"noise_multiple": self.detectability_noise_multiple,
                              "sustain_samples": self.detectability_sustain_samples},
            **{section: {f.name: _jsonable(getattr(getattr(self, section), f.name)) for f in _fields(cls)}
               for section, cls in _SECTIONS.items()},
            "sensors": {"noise_std": {c: self.sensors.noise_std[c] for c in MEASURED_CHANNELS},
                        "resolution": {c: self.sensors.resolution[c] for c in MEASURED_CHANNELS}},
            "splits": splits,
        }

    @property
    def hash(self) -> str:
        """SHA-256 (hex) of the normalised recipe, ``json.dumps(to_dict(), sort_keys=True,
        separators=(",", ":"))``: two recipes with the same hash describe the same dataset."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    # ---- splits and classes ----

    def split(self, split: str) -> SplitSpec:
        """The `SplitSpec` of ``split`` (one of `SPLITS`)."""
        return self.splits[_split_index(split)]

    @property
    def classes(self) -> tuple[int, ...]:
        """Class ids the ``"classes"`` balance cycles through: healthy, then each fault class of nonzero
        ``faults.class_weights``, in `FAULT_CLASSES` order."""
        return (0,) + tuple(c + 1 for c, w in enumerate(self.faults.class_weights) if w > 0)

    def class_counts(self, split: str) -> dict[str, int]:
        """Planned episodes of ``split`` per class name (``"classes"`` balance only)."""
        if self.balance != "classes":
            raise ValueError(f"class_counts needs balance = 'classes', this recipe has balance = {self.balance!r}")
        n, classes = self.split(split).episodes, self.classes
        return {FAULT_CLASSES[c]: n // len(classes) + (1 if i < n % len(classes) else 0)
                for i, c in enumerate(classes)}

    # ---- episodes ----

    def episode_seed(self, split: str, index: int) -> int:
        """Seed of episode ``index`` of ``split``, an int in [0, 2**63): a function of the root seed, the
        split and the index only."""
        s = _split_index(split)
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or index < 0:
            raise ValueError(f"index must be an int >= 0, got {index!r}")
        state = np.random.SeedSequence([self.root_seed, s, int(index)]).generate_state(1, np.uint64)[0]
        return int(state >> np.uint64(1))

    def plan(self, split: str) -> list[PlannedEpisode]:
        """Every episode of ``split``, in index order. Episode ids are global: train 0..n_train−1, then
        val, test and test_shift continue the numbering."""
        s = _split_index(split)
        first = sum(spec.episodes for spec in self.splits[:s])
        classes = self.classes if self.balance == "classes" else None
        return [PlannedEpisode(first + k, split, k, self.episode_seed(split, k),
                               None if classes is None else classes[k % len(classes)])
                for k in range(self.splits[s].episodes)]

    def with_episodes(self, episodes: int) -> Recipe:
        """A smaller copy for trials: every split keeps min(its count, ``episodes``) episodes, with the same
        seeds for the kept indices."""
        if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 0:
            raise ValueError(f"episodes must be an int >= 0, got {episodes!r}")
        return dataclasses.replace(self, splits=tuple(dataclasses.replace(s, episodes=min(s.episodes, int(episodes)))
                                                      for s in self.splits))

    # ---- distributions ----

    def distribution(self, split: str, class_id: int | None = None) -> EpisodeDistribution:
        """The episode distribution of ``split``: the base one with the split's held-out overrides, its
        faults conditioned on ``class_id`` when given (0 healthy: ``fault_probability`` 0; c >= 1:
        ``fault_probability`` 1 and ``class_weights`` one-hot on c)."""
        spec = self.split(split)
        sections = {name: {} for name in _SECTIONS}
        for key, value in spec.held_out.items():
            section, field = key.split(".")
            sections[section][field] = value
        if "kinds" in sections["mission"]:
            sections["mission"]["kind_weights"] = None
        if class_id is not None:
            if isinstance(class_id, bool) or not isinstance(class_id, (int, np.integer)) \
                    or not 0 <= class_id < len(FAULT_CLASSES):
                raise ValueError(f"class_id must be None or an int in [0, {len(FAULT_CLASSES) - 1}] "
                                 f"({', '.join(FAULT_CLASSES)}), got {class_id!r}")
            if class_id == 0:
                sections["faults"]["fault_probability"] = 0.0
            else:
                sections["faults"]["fault_probability"] = 1.0
                sections["faults"]["class_weights"] = tuple(1.0 if c == class_id else 0.0 for c in range(1, 5))
        return EpisodeDistribution(**{name: dataclasses.replace(getattr(self, name), **changes) if changes
                                      else getattr(self, name) for name, changes in sections.items()})

    def env_kwargs(self, split: str, class_id: int | None = None) -> dict[str, Any]:
        """Keywords of ``gymnasium.make("ema_env/FaultDetection-v0", **kwargs)`` whose episodes are this
        recipe's for ``split`` (and ``class_id``, see `distribution`): ``duration_s``, ``sample_period_s``
        and the ``mission``, ``faults``, ``conditions`` and ``sensors`` instances."""
        dist = self.distribution(split, class_id)
        return {"duration_s": self.duration_s, "sample_period_s": self.sample_period_s, "mission": dist.mission,
                "faults": dist.faults, "conditions": dist.conditions, "sensors": self.sensors}


def _split_index(split: str) -> int:
    try:
        return SPLITS.index(split)
    except ValueError:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}") from None


# ---- parsing ----

class _Parser:
    """Validation of one recipe's raw data; every error names the source and the key path."""

    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, path: str, message: str) -> ValueError:
        return ValueError(f"{self.source}: {path}: {message}")

    def table(self, path: str, value: Any, allowed: tuple[str, ...]) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.error(path, f"must be a table, got {value!r}")
        for key in value:
            if key not in allowed:
                raise self.error(f"{path}.{key}" if path else str(key), f"unknown key; allowed: {list(allowed)}")
        return value

    def int_(self, path: str, value: Any, low: int, high: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low \
                or (high is not None and value >= high):
            bound = f"[{low}, {high})" if high is not None else f">= {low}"
            raise self.error(path, f"must be an int {'in ' if high is not None else ''}{bound}, got {value!r}")
        return int(value)

    def real(self, path: str, value: Any, low: float, high: float = math.inf, low_open: bool = True) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not math.isfinite(value) or (value <= low if low_open else value < low) or value > high:
            bound = f"{'>' if low_open else '>='} {low}" + ("" if high == math.inf else f" and <= {high}")
            raise self.error(path, f"must be a finite number {bound}, got {value!r}")
        return float(value)

    def choice(self, path: str, value: Any, allowed: tuple[str, ...]) -> str:
        if not isinstance(value, str) or value not in allowed:
            raise self.error(path, f"must be one of {list(allowed)}, got {value!r}")
        return value

    def fields(self, path: str, cls: type, value: Any, base: Any = None) -> Any:
        """An instance of the distribution ``cls`` from a table of its fields (applied to ``base``, or to
        the defaults), TOML arrays as tuples and integers as floats where the field is a float."""
        names = tuple(f.name for f in _fields(cls))
        given = self.table(path, {} if value is None else value, names)
        types_ = {f.name: str(f.type) for f in _fields(cls)}
        changes = {k: _coerce(types_[k], v) for k, v in given.items()}
        try:
            return cls(**changes) if base is None else dataclasses.replace(base, **changes)
        except (ValueError, TypeError) as e:
            match = re.search(rf"{cls.__name__}\.(\w+)", str(e))
            where = f"{path}.{match.group(1)}" if match and match.group(1) in names else path
            raise self.error(where, str(e)) from None

    def sensors(self, value: Any) -> SensorModel:
        given = self.table("sensors", {} if value is None else value, _SENSOR_KEYS)
        kwargs = {}
        for key, channels in given.items():
            for channel in self.table(f"sensors.{key}", channels, MEASURED_CHANNELS):
                kwargs.setdefault(key, {})[channel] = channels[channel]
                try:
                    SensorModel(**{key: {channel: channels[channel]}})
                except ValueError as e:
                    raise self.error(f"sensors.{key}.{channel}", str(e)) from None
        return SensorModel(**kwargs)

    def channels(self, value: Any) -> tuple[str, ...]:
        if value is None:
            return MEASURED_CHANNELS
        if isinstance(value, str) or not isinstance(value, (list, tuple)) or not value:
            raise self.error("channels", f"must be a non-empty list of measured channels "
                                         f"({', '.join(MEASURED_CHANNELS)}), got {value!r}")
        for i, c in enumerate(value):
            if c not in MEASURED_CHANNELS:
                raise self.error(f"channels[{i}]", f"{c!r} is not a measured channel; allowed: "
                                                   f"{', '.join(MEASURED_CHANNELS)}")
        if len(set(value)) != len(value):
            raise self.error("channels", f"must not repeat a channel, got {list(value)!r}")
        return tuple(value)

    def splits(self, value: Any, base: Mapping[str, Any]) -> tuple[SplitSpec, ...]:
        table = self.table("splits", value, SPLITS)
        specs = []
        for name in SPLITS:
            path = f"splits.{name}"
            if name not in table:
                raise self.error(path, f"missing; every recipe has the splits {list(SPLITS)}")
            allowed = ("episodes",) + (tuple(_SECTIONS) if name == SHIFT_SPLIT else ())
            entry = table[name]
            if isinstance(entry, Mapping) and name != SHIFT_SPLIT:
                for section in _SECTIONS:
                    if section in entry:
                        raise self.error(f"{path}.{section}", f"held-out overrides are allowed only under splits."
                                                              f"{SHIFT_SPLIT}; allowed keys here: {list(allowed)}")
            entry = self.table(path, entry, allowed)
            if "episodes" not in entry:
                raise self.error(f"{path}.episodes", "missing; the number of episodes (an int >= 0) is required")
            episodes = self.int_(f"{path}.episodes", entry["episodes"], 0)
            held_out: dict[str, Any] = {}
            if name == SHIFT_SPLIT:
                for section in _SECTIONS:
                    if section in entry:
                        held_out.update(self.held_out(f"{path}.{section}", section, entry[section], base[section]))
                if not held_out:
                    raise self.error(path, "a recipe must hold at least one held-out condition: a range of "
                                           "[splits.test_shift.mission|faults|conditions] disjoint from the base "
                                           "range, or mission.kinds disjoint from the base kinds")
            specs.append(SplitSpec(name, episodes, types.MappingProxyType(held_out)))
        return tuple(specs)

    def held_out(self, path: str, section: str, value: Any, base: Any) -> dict[str, Any]:
        cls = _SECTIONS[section]
        names = tuple(f.name for f in _fields(cls))
        allowed = _held_out_fields(section)
        if not isinstance(value, Mapping):
            raise self.error(path, f"must be a table, got {value!r}")
        for key in value:
            if key not in names:
                raise self.error(f"{path}.{key}", f"unknown key; allowed: {list(allowed)}")
            if key not in allowed:
                raise self.error(f"{path}.{key}", f"only range fields and mission.kinds can be held out; "
                                                  f"allowed: {list(allowed)}")
        changes = dict(value)
        if "kinds" in changes:
            changes["kind_weights"] = None
        shifted = self.fields(path, cls, changes, base)
        out = {}
        for key in (f for f in names if f in value):
            held, own = getattr(shifted, key), getattr(base, key)
            if key == "kinds":
                common = sorted(set(held) & set(own))
                if common:
                    raise self.error(f"{path}.kinds", f"held-out kinds {list(held)} must be disjoint from the base "
                                                      f"kinds {list(own)}; both have {common}")
            elif _overlap(held, own):
                raise self.error(f"{path}.{key}", f"held-out range {list(held)} overlaps the base range "
                                                  f"{section}.{key} = {list(own)}; they may only touch")
            out[f"{section}.{key}"] = tuple(held)
        return out


def _coerce(annotation: str, value: Any) -> Any:
    """TOML arrays as tuples; integers as floats where the field's type is a float."""
    floats = "float" in annotation

    def one(v: Any) -> Any:
        return float(v) if floats and isinstance(v, (int, np.integer)) and not isinstance(v, bool) else v
    if isinstance(value, list):
        value = tuple(value)
    if isinstance(value, tuple):
        return tuple(one(v) for v in value)
    return one(value)


def _overlap(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Whether the ranges [a0, a1] and [b0, b1] share more than an endpoint (a point range inside or
    equal to the other counts as shared)."""
    if max(a[0], b[0]) < min(a[1], b[1]):
        return True
    point_in = lambda p, r: r[0] < p[0] < r[1] or (r[0] == r[1] == p[0])
    return (a[0] == a[1] and point_in(a, b)) or (b[0] == b[1] and point_in(b, a))


def parse_recipe(data: Mapping[str, Any], source: str = "<recipe>") -> Recipe:
    """The validated `Recipe` of ``data`` (a parsed TOML document, or a `Recipe.to_dict`); ``source`` names
    it in error messages. ValueError naming the key path on an unknown key, a missing key or a bad value."""
    p = _Parser(source)
    data = p.table("", data, _TOP_KEYS)
    for key in _REQUIRED_KEYS:
        if key not in data:
            raise p.error(key, f"missing; required keys: {list(_REQUIRED_KEYS)}")
    name = data["name"]
    if not isinstance(name, str) or not _NAME_PATTERN.fullmatch(name):
        raise p.error("name", f"must be a non-empty string of [a-z0-9-], got {name!r}")
    description = data["description"]
    if not isinstance(description, str) or not description.strip():
        raise p.error("description", f"must be a non-empty string, got {description!r}")
    root_seed = p.int_("root_seed", data["root_seed"], 0, 2**63)
    duration_s = p.real("duration_s", data["duration_s"], 0.0)
    sample_period_s = p.real("sample_period_s", data.get("sample_period_s", 1.0e-3), 0.0, 1.0)
    n_samples = round(duration_s / sample_period_s)
    if n_samples < 1 or abs(n_samples * sample_period_s - duration_s) > 1e-9 * duration_s:
        raise p.error("duration_s", f"must be a whole number (>= 1) of sample periods sample_period_s = "
                                    f"{sample_period_s} s, got {duration_s} s")
    channels = p.channels(data.get("channels"))
    healthy_twins = data.get("healthy_twins", False)
    if not isinstance(healthy_twins, bool):
        raise p.error("healthy_twins", f"must be true or false, got {healthy_twins!r}")
    shard_episodes = p.int_("shard_episodes", data.get("shard_episodes", 16), 1)
    balance = p.choice("balance", data.get("balance", "classes"), BALANCES)
    detect = p.table("detectability", data.get("detectability", {}), _DETECTABILITY_KEYS)
    noise_multiple = p.real("detectability.noise_multiple", detect.get("noise_multiple", 4.0), 0.0)
    sustain = p.int_("detectability.sustain_samples", detect.get("sustain_samples", 10), 1)
    base = {section: p.fields(section, cls, data.get(section)) for section, cls in _SECTIONS.items()}
    sensors = p.sensors(data.get("sensors"))
    splits = p.splits(data["splits"], base)
    recipe = Recipe(name, description, root_seed, duration_s, sample_period_s, channels, healthy_twins,
                    shard_episodes, balance, noise_multiple, sustain, splits, base["mission"], base["faults"],
                    base["conditions"], sensors)
    for split, prefix in (("train", ""), (SHIFT_SPLIT, f"splits.{SHIFT_SPLIT}.")):
        try:                                      # the environment accepts the base and the held-out ones
            fault_detection_config(**recipe.env_kwargs(split))
        except ValueError as e:
            raise ValueError(f"{source}: {prefix}{e}") from None
    return recipe


def load_recipe(path: str | os.PathLike) -> Recipe:
    """The `Recipe` of the TOML file ``path``. ValueError naming the file when it is missing, is not
    valid TOML or holds a bad recipe."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10: the ``data`` extra installs tomli
        import tomli as tomllib
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ValueError(f"{os.fspath(path)}: no such recipe file") from None
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{os.fspath(path)}: not a valid TOML file: {e}") from None
    return parse_recipe(data, source=os.fspath(path))
