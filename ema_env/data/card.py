"""The dataset card of a generated dataset: the Hugging Face dataset-card form (YAML header) with the
sections of "Datasheets for Datasets" and what a fault dataset needs on top, written from the recipe,
the manifest and the data themselves (counts, size, generation time), never by hand.

``ema-env card DIR --out datasets/<name>.md`` writes it; `render_card` returns it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

from ema_env.faults import FAULT_CLASSES, SEVERITY_UNITS

from . import store
from .generate import DATA_KINDS, class_counts
from .recipe import SHIFT_SPLIT, SPLITS, Recipe, parse_recipe

__all__ = ["render_card", "episode_counts", "COUNTS_HEADING"]

#: Heading of the card's table of episodes per split and class (read back by the tests).
COUNTS_HEADING = "### Episodes per split and class"

_UNITS = {"_m": "m", "_m_s": "m/s", "_rad_s": "rad/s", "_nm": "N·m", "_n": "N", "_degc": "°C", "_w": "W", "_j": "J"}


def _unit(name: str) -> str:
    for suffix, unit in sorted(_UNITS.items(), key=lambda kv: -len(kv[0])):
        if name.endswith(suffix):
            return unit
    return "-"


def episode_counts(root: str | Path) -> dict[str, dict[str, int]]:
    """Episodes per split and class name, read from the episodes tables of a generated dataset."""
    return {split: class_counts(root, split) for split in SPLITS}


def _size_category(n: int) -> str:
    for limit, label in ((1_000, "n<1K"), (10_000, "1K<n<10K"), (100_000, "10K<n<100K"), (1_000_000, "100K<n<1M")):
        if n < limit:
            return label
    return "n>1M"


def _bytes(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1000.0 or unit == "TB":
            return f"{n:.3g} {unit}"
        n /= 1000.0
    raise AssertionError


def _duration(seconds: float) -> str:
    if math.isnan(seconds):
        return "—"
    return f"{seconds:.3g} s" if seconds >= 1.0 else f"{seconds * 1e3:.3g} ms"


def _range(value: Any, unit: str = "") -> str:
    if isinstance(value, (list, tuple)) and len(value) == 2 and all(isinstance(v, (int, float)) for v in value):
        return f"{value[0]:g} to {value[1]:g}{(' ' + unit) if unit else ''}"
    if isinstance(value, (list, tuple)):
        return ", ".join(str(v) for v in value)
    return f"{value:g}{(' ' + unit) if unit else ''}" if isinstance(value, (int, float)) else str(value)


def _header(recipe: Recipe, manifest: dict) -> list[str]:
    n = sum(s["episodes"] for s in manifest["splits"].values())
    kinds = [k for k in DATA_KINDS if any(f["path"].startswith(k + "/") for f in manifest["files"])]
    lines = ["---", "license: mit", f'pretty_name: "{recipe.name}: simulated EMA fault detection and isolation"',
             "task_categories:", "- time-series-classification",
             "tags:", "- fault-detection", "- prognostics-and-health-management", "- electromechanical-actuator",
             "- aerospace", "- simulation",
             "size_categories:", f"- {_size_category(n)}", "configs:"]
    for kind in kinds:
        lines += [f"- config_name: {kind}"] + (["  default: true"] if kind == "samples" else []) + ["  data_files:"]
        for split in SPLITS:
            if manifest["splits"][split]["episodes"]:
                lines += [f"  - split: {split}", f"    path: {kind}/split={split}/*.parquet"]
    return lines + ["---", ""]


def _counts_table(counts: dict[str, dict[str, int]]) -> list[str]:
    lines = [COUNTS_HEADING, "", "| split | " + " | ".join(FAULT_CLASSES) + " | all |",
             "|---|" + "---|" * (len(FAULT_CLASSES) + 1)]
    for split in SPLITS:
        row = counts[split]
        lines.append(f"| {split} | " + " | ".join(str(row[c]) for c in FAULT_CLASSES) + f" | {sum(row.values())} |")
    total = {c: sum(counts[s][c] for s in SPLITS) for c in FAULT_CLASSES}
    lines.append("| all | " + " | ".join(str(total[c]) for c in FAULT_CLASSES) + f" | {sum(total.values())} |")
    return lines + [""]


def _sizes(manifest: dict) -> dict[str, int]:
    sizes = {k: 0 for k in DATA_KINDS}
    for f in manifest["files"]:
        kind = f["path"].split("/", 1)[0]
        if kind in sizes:
            sizes[kind] += int(f["bytes"])
    return sizes


def _detectability(root: Path) -> dict[str, tuple[int, int, float]]:
    """Per fault class (and "all"): faulty episodes, how many become detectable, and the median delay from
    the onset to detectability [s]."""
    table = pq.read_table(root / "episodes", columns=["fault_class_id", "fault_onset_s", "detectable_from_s"])
    cls = table.column("fault_class_id").to_numpy()
    onset = table.column("fault_onset_s").to_numpy()
    det = table.column("detectable_from_s").to_numpy()
    out = {}
    for name, mask in [*((FAULT_CLASSES[c], cls == c) for c in range(1, len(FAULT_CLASSES))), ("all", cls > 0)]:
        found = mask & ~np.isnan(det)
        delay = float(np.median(det[found] - onset[found])) if found.any() else math.nan
        out[name] = (int(mask.sum()), int(found.sum()), delay)
    return out


def render_card(root: str | Path) -> str:
    """The card of the dataset in ``root`` (verified first: a card describes a valid dataset only)."""
    root = Path(root)
    problems = store.verify(root)
    if problems:
        raise store.DatasetError("cannot describe an invalid dataset:\n" + "\n".join(problems))
    manifest = store.read_manifest(root)
    recipe = parse_recipe(manifest["recipe"], source=str(root / "manifest.json"))
    r = manifest["recipe"]
    counts = episode_counts(root)
    sizes = _sizes(manifest)
    simulated_s = sum(s["episodes"] for s in manifest["splits"].values()) * recipe.duration_s
    detectability = _detectability(root)
    n_faulty, n_detectable, delay_s = detectability["all"]
    shift = recipe.split(SHIFT_SPLIT).held_out
    faults, cond, mission = r["faults"], r["conditions"], r["mission"]
    rate_hz = 1.0 / recipe.sample_period_s
    out = _header(recipe, manifest)
    out += [f"# {recipe.name}", "", recipe.description, "",
            "| | |", "|---|---|",
            f"| simulator | ema-env {manifest['ema_env_version']} (`ema_env/FaultDetection-v0`, full model level) |",
            f"| recipe | `ema_env/data/recipes/{recipe.name}.toml`, hash `{recipe.hash}` |",
            f"| root seed | {recipe.root_seed} |",
            f"| episodes | {sum(sum(c.values()) for c in counts.values())} of {recipe.duration_s:g} s, "
            f"{rate_hz:g} Hz ({round(recipe.duration_s * rate_hz) + 1} samples each) |",
            f"| size on disk | {_bytes(sum(sizes.values()))} (" + ", ".join(f"{k} {_bytes(v)}" for k, v in sizes.items()
                                                               if v) + f"); {_bytes(sum(sizes.values()) / simulated_s)}"
            " per simulated second |",
            f"| generation time | {manifest['generation_time_s']:.0f} s (the last run that wrote shards; a "
            "resumed run counts only its own) |",
            f"| versions | Python {manifest['python']}, " + ", ".join(f"{k} {v}" for k, v in
                                                                   manifest["versions"].items() if v) + " |",
            "", "Regenerate it, bit for bit, and check it:", "", "```bash",
            f"ema-env generate {recipe.name} --out {recipe.name}", f"ema-env verify {recipe.name}",
            "```", ""]
    out += ["## Motivation", "",
            "Fault detection and isolation (FDI) for the electromechanical actuators of flight controls needs "
            "labelled data of faults that are rare, dangerous and expensive to provoke on hardware. This dataset "
            "is simulated from a physics model of a direct-drive EMA (Fu, Maré & Fu 2016): cascade control, "
            "current loop, rotor inertia, nut-screw friction with stick-slip, backlash and compliance, a thermal "
            "port and end-stops, with faults injected at known times and severities, so that every label is "
            "exact and every episode can be regenerated alone from its seed.", ""]
    out += ["## Composition", "",
            "Each episode is one flight-control actuator under a drawn mission (position command and air load), "
            "drawn operating conditions and at most one fault. Files (Parquet, zstd, one file per shard of "
            f"{recipe.shard_episodes} episodes, the split in the path):", "",
            "| files | one row per | columns |", "|---|---|---|",
            "| `samples/split=*/part-*.parquet` | sample | `episode_id`, `sample`, `time_s` [s], the measured "
            "channels (below), `class_id`, `fault_active`, `severity` (0-1), `severity_si` (class unit) |",
            "| `true/split=*/part-*.parquet` | sample | `episode_id`, `sample`, `time_s`, every true SI channel of "
            "the simulator (`ema_env.CHANNELS`): forces, friction, backlash, jam force, energies; not observable "
            "on a real actuator, skip them for detection |",
            "| `episodes/split=*/part-*.parquet` | episode | every drawn value: `episode_seed`, `fault_class_id`, "
            "`fault_class_name`, `jam_kind`, `fault_onset_s`, `fault_ramp_s`, `growth_law`, `severity`, "
            "`severity_si`, `severity_unit`, ambient and initial temperatures, sensor noise and resolution "
            "scales, the drawn friction, stiffness, inertia and mass, `mission_kind`, `aero_stiffness_n_per_m`, "
            "`n_samples`, `detectable_from_s`, `diverged` |"]
    if recipe.healthy_twins:
        out.append("| `twins/split=*/part-*.parquet` | sample | the healthy twin of each faulty episode (same seed, "
                   "mission, conditions and sensor noise, no fault), as `samples` |")
    out += ["", "Measured channels (SI; noise standard deviation before the per-episode scale):", "",
            "| channel | unit | noise std |", "|---|---|---|"]
    out += [f"| `{c}` | {_unit(c)} | {recipe.sensors.noise_std[c]:g} |" for c in recipe.channels]
    out += ["", *_counts_table(counts)]
    out += ["### Faults", "",
            "| class | severity unit | drawn |", "|---|---|---|",
            f"| jam | {SEVERITY_UNITS[1]} | partial (probability {1 - faults['full_jam_probability']:g}): "
            f"{_range(faults['partial_jam_force_fraction'])} × the largest force the saturated motor breaks away "
            f"in the episode's loads; full: {_range(faults['full_jam_force_fraction'])} × the force that locks it "
            "whatever the loads (`jam_kind`; severity = force over the lock force) |",
            f"| wear | {SEVERITY_UNITS[2]} | added free-play {_range(faults['wear_backlash_m'], 'm')} |",
            f"| cooling_loss | {SEVERITY_UNITS[3]} | remaining conductance fraction "
            f"{_range(faults['cooling_factor'])} |",
            f"| free_run | {SEVERITY_UNITS[4]} | the transmission disconnects |",
            "",
            f"Onset: {_range(faults['onset_fraction'])} of the episode. Growth law: a step with probability "
            f"{faults['step_probability']:g}, otherwise a linear ramp over {_range(faults['ramp_fraction'])} of the "
            "episode (a free-run is always a step).", ""]
    out += ["### Operating conditions per split", "",
            "| | train, val, test | test_shift |", "|---|---|---|",
            f"| ambient temperature [°C] | {_range(cond['ambient_temperature_degc'])} | "
            f"{_range(shift.get('conditions.ambient_temperature_degc', cond['ambient_temperature_degc']))} |",
            f"| housing above ambient at start [K] | {_range(cond['initial_excess_temperature_k'])} | same |",
            f"| mission kinds | {_range(mission['kinds'])} | {_range(shift.get('mission.kinds', mission['kinds']))} |"]
    for key, value in shift.items():
        if key in ("conditions.ambient_temperature_degc", "mission.kinds"):
            continue
        section, field = key.split(".")
        out.append(f"| {section} `{field}` | {_range(r[section][field])} | {_range(value)} |")
    out += [f"| friction, stiffness, inertia, surface mass tolerances | ±{cond['friction_tolerance']:g}, "
            f"±{cond['stiffness_tolerance']:g}, ±{cond['inertia_tolerance']:g}, ±{cond['surface_mass_tolerance']:g} "
            "| same |",
            f"| sensor noise, resolution scales | {_range(cond['sensor_noise_scale'])}, "
            f"{_range(cond['sensor_resolution_scale'])} | same |", "",
            "`test_shift` draws every held-out condition from its held-out range only, and the other splits "
            "never draw from it: scores on `test_shift` measure generalisation to conditions never seen in "
            "training.", ""]
    out += ["## Collection process", "",
            "No real actuator is measured: each episode is simulated by `ema-env generate` on the compiled "
            "kernel of ema-env (fixed-step RK4, 0.1 ms) exactly as the `ema_env/FaultDetection-v0` environment "
            "runs it under its nominal controller: for the same episode seed, the stored measured channels are "
            "what the environment measures before normalising them (tested bit for bit). Episode k of a split "
            "depends on the root seed, the split and k only: the bytes do not depend on the number of workers "
            f"or the scheduler. Missions: {_range(mission['kinds'])}; amplitude {_range(mission['amplitude_m'], 'm')}; "
            f"air load of an aerodynamic spring ({_range(mission['aero_stiffness_n_per_m'], 'N/m')}), a trim bias "
            f"({_range(mission['load_bias_n'], 'N')}), turbulence and gusts.", ""]
    out += ["## Labelling", "",
            "- A sample is faulty from the fault's onset on: `fault_active` = `time_s` ≥ `fault_onset_s`, "
            "`class_id` the episode's class then (0 before the onset and in healthy episodes).",
            "- `severity` and `severity_si` grow with the fault: 0 before the onset, then the step or ramp of "
            "the growth law up to the episode's full severity.",
            f"- `detectable_from_s`: each faulty episode is also simulated as its healthy twin (same seed, mission, "
            "conditions and sensor noise stream, no fault); it is the first time from which a noisy measured "
            f"channel of the faulty run differs from the twin's by more than {recipe.detectability_noise_multiple:g} "
            f"× that sensor's noise standard deviation for {recipe.detectability_sustain_samples} consecutive samples, "
            "NaN if never (and for healthy episodes). Since the noise is the same in both runs, the difference is "
            f"the fault's physical effect. Here {n_detectable} of {n_faulty} faulty episodes become detectable, a "
            f"median {_duration(delay_s)} after their onset.",
            "- Class ids: " + ", ".join(f"{k} {c}" for k, c in enumerate(FAULT_CLASSES)) + ".", "",
            "| fault class | episodes | detectable within the episode | median delay onset → detectable |",
            "|---|---|---|---|"]
    out += [f"| {name} | {n} | {found} | {_duration(delay)} |" for name, (n, found, delay) in detectability.items()]
    out += [""]
    out += ["## Uses", "",
            "Training and evaluating fault detectors and isolators (classical, neural, model-based) on causal "
            "windows of the measured channels, with detection delays read against `detectable_from_s`. "
            "Load it with ema-env or as plain Parquet:", "", "```python",
            "import ema_env.data", f'ds = ema_env.data.load("{recipe.name}", split="train")  # checksums verified',
            "X, y = ds.windows(length=256, stride=64)        # causal windows, label of the last sample",
            "", "import pyarrow.dataset as pads",
            f'samples = pads.dataset("{recipe.name}/samples", format="parquet", partitioning="hive")',
            "", "import pandas as pd, polars as pl, duckdb",
            f'pd.read_parquet("{recipe.name}/samples/split=train")',
            f'pl.scan_parquet("{recipe.name}/samples/split=train/*.parquet")',
            f"duckdb.sql(\"SELECT * FROM read_parquet('{recipe.name}/samples/*/*.parquet', hive_partitioning=true)\")",
            "```", "",
            "Out of scope: certification evidence or any claim about a specific aircraft actuator; the model is a "
            "published research model with documented assumptions, not a validated digital twin.", ""]
    out += ["## Limitations", "",
            "- One actuator design (the paper's Tables 2-3), one fault at a time, faults that appear and grow "
            "but never heal.",
            "- Sensors are white-noise, quantised and synchronous; no sensor faults, dropouts or drifts.",
            "- The support compliance and parasitic motions of the paper's eqs. 19-20 are not modelled; the "
            "thermal model is one lumped housing (documented in ema-env's `docs/model.md`).",
            f"- Episodes are {recipe.duration_s:g} s long: slow faults (a cooling loss) change the housing temperature "
            "by millikelvins per second; their detectability is in `detectable_from_s`.", ""]
    out += ["## Maintenance", "",
            "Maintained with ema-env; the recipe and this card are versioned with it. A change of the simulator "
            "that changes the data changes the recipe's manifest (package version, recipe hash): results on this "
            "dataset should quote the recipe hash. Report problems on the ema-env issue tracker.", ""]
    return "\n".join(out)
