"""Command-line interface: ``ema-env quickstart | reproduce | simulate | info | generate | verify | card | score |
export-minari`` (also ``python -m ema_env``).

* ``quickstart --out DIR [--workers N]``: generate ``ema-fdi-mini``, fit and score every baseline detector
  on its test and test_shift splits, and write ``DIR/report.md`` with the leaderboard, its figures and
  one report per detector and split (`ema_env.scoring.leaderboard`).
* ``reproduce --out DIR [--no-figures]``: the physics check: the paper's Figs. 15-18 (`ema_env.reproduce`),
  PNG figures and ``DIR/figures.json``, and a short table of the key metrics.
* ``simulate --level L --duration-s T --step-m A --step-time-s T0 --load-n F --load-time-s T1
  [--jam-n F --jam-onset-s T] --out FILE.csv|FILE.npz``: one step + load scenario, all channels written.
* ``info``: version, model levels, the parameters of `EMAParams.paper` with their units, the channels.
* ``generate RECIPE --out DIR [--workers N | --scheduler ADDRESS] [--episodes K] [--overwrite]``: generate or
  resume a labelled fault dataset (`ema_env.data.generate`).
* ``score --detector NAME|module:Class --dataset DIR [--split S] --out DIR``: fit a detector on the train
  split (thresholds from train and val) and score it (`ema_env.scoring`), writing report.json, episodes.csv
  and report.md.
* ``card DIR --out FILE``: the dataset card of a generated dataset (`ema_env.data.card`).
* ``verify DIR``: check a dataset folder against its ``manifest.json`` (sizes, SHA-256, Parquet row counts,
  stray files; `ema_env.data.store.verify`): one OK line and status 0, or each problem on stderr and status 1.
* ``export-minari DATASET_ID [--env ID] [--episodes N] [--policy zero|random] [--seed S] [--duration-s T]
  [--data-path DIR]``: record environment episodes under a policy as a Minari dataset, with the fault labels
  of every step in its infos (`ema_env.data.minari_export.export_minari`; needs ``ema-env[minari]``).

Errors in the arguments exit with status 2 and a message on stderr.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import math
import sys
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

__all__ = ["main", "build_parser", "unit_of"]

#: Unit of a parameter from the suffix of its field name (longest suffix wins); ASCII for any terminal.
_UNIT_SUFFIXES = {
    "_rad_s_per_m": "(rad/s)/m",
    "_nm_s_per_rad": "N*m*s/rad",
    "_n_s_per_m": "N*s/m",
    "_n_per_m": "N/m",
    "_j_per_k": "J/K",
    "_w_per_k": "W/K",
    "_per_k": "1/K",
    "_kg_m2": "kg*m^2",
    "_rad_s": "rad/s",
    "_m_s": "m/s",
    "_nm": "N*m",
    "_hz": "Hz",
    "_kg": "kg",
    "_degc": "degC",
    "_n": "N",
    "_m": "m",
    "_s": "s",
    "_j": "J",
    "_w": "W",
}


def unit_of(field_name: str) -> str:
    """Unit of a quantity from the SI suffix of its name, e.g. ``"lead_m"`` -> ``"m"``; ``"-"`` if none."""
    for suffix in sorted(_UNIT_SUFFIXES, key=len, reverse=True):
        if field_name.endswith(suffix):
            return _UNIT_SUFFIXES[suffix]
    return "-"


class _ArgumentError(Exception):
    """A semantic error in the arguments (reported with exit status 2)."""


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def _positive_float(text: str) -> float:
    value = _finite_float(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def _int_at_least(low: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be >= {low}, got {text!r}")
        return value

    return parse


_positive_int = _int_at_least(1)
_non_negative_int = _int_at_least(0)


def _non_negative_float(text: str) -> float:
    value = _finite_float(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ema-env``."""
    from ema_env.levels import LEVELS

    parser = argparse.ArgumentParser(prog="ema-env", description="Flight-control EMA simulator (Fu, Maré & Fu "
                                     "2016): reproduce the paper's figures, run a scenario, show the model.")
    sub = parser.add_subparsers(dest="command",
                                metavar="{quickstart,reproduce,simulate,info,generate,verify,card,score,"
                                        "export-minari}")
    sub.required = True

    qs = sub.add_parser("quickstart", help="generate ema-fdi-mini, fit and score the baseline detectors, write "
                        "DIR/report.md")
    qs.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    qs.add_argument("--workers", type=_positive_int, default=None,
                    help="worker processes for the dataset (default: the number of cores)")

    rep = sub.add_parser("reproduce", help="the physics check: the paper's Figs. 15-18 (figures and figures.json)")
    rep.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    rep.add_argument("--no-figures", action="store_true", help="metrics only (no matplotlib needed)")

    sim = sub.add_parser("simulate", help="simulate a position step followed by a load step, write all channels")
    sim.add_argument("--level", default="advanced", choices=sorted(LEVELS), help="model level (default advanced)")
    sim.add_argument("--duration-s", type=_positive_float, default=2.0, help="length of the run [s] (default 2)")
    sim.add_argument("--step-m", type=_finite_float, default=0.010,
                     help="position command step [m] (default 0.010)")
    sim.add_argument("--step-time-s", type=_non_negative_float, default=0.1, help="time of the step [s] (default 0.1)")
    sim.add_argument("--load-n", type=_finite_float, default=0.0,
                     help="air load step [N], opposing extension (default 0)")
    sim.add_argument("--load-time-s", type=_non_negative_float, default=1.0,
                     help="time of the load step [s] (default 1)")
    sim.add_argument("--jam-n", type=_positive_float, default=None,
                     help="jam stiction force [N] (level full; needs --jam-onset-s)")
    sim.add_argument("--jam-onset-s", type=_non_negative_float, default=None, help="jam onset [s] (needs --jam-n)")
    sim.add_argument("--backlash-m", type=_finite_float, default=None,
                     help="compliance parameter x0 [m]: > 0 backlash, < 0 preload (default: paper's 0)")
    sim.add_argument("--ambient-degc", type=_finite_float, default=20.0, help="ambient temperature [degC]")
    sim.add_argument("--output-rate-hz", type=_positive_float, default=1000.0,
                     help="sampling rate of the written trajectory [Hz] (default 1000)")
    sim.add_argument("--out", required=True, type=Path, metavar="FILE", help="output file, .csv or .npz")

    sub.add_parser("info", help="version, model levels, parameters with units, channels")

    gen = sub.add_parser("generate", help="generate (or resume) a labelled fault dataset from a recipe")
    gen.add_argument("recipe", metavar="RECIPE",
                     help="a built-in recipe's name (ema-fdi-mini, ema-fdi-v0) or a recipe file")
    gen.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    gen.add_argument("--workers", type=_positive_int, default=None,
                     help="local worker processes (default: the number of cores)")
    gen.add_argument("--scheduler", default=None, metavar="ADDRESS",
                     help="address of a running dask.distributed scheduler (instead of local processes)")
    gen.add_argument("--episodes", type=_positive_int, default=None, metavar="K",
                     help="a smaller copy for trials: at most K episodes per split")
    gen.add_argument("--overwrite", action="store_true", help="replace another recipe's dataset in DIR")
    gen.add_argument("--no-progress", action="store_true", help="no progress bar")

    ver = sub.add_parser("verify", help="check a dataset folder against its manifest (sizes, SHA-256, row counts)")
    ver.add_argument("dir", type=Path, metavar="DIR", help="dataset folder (holding manifest.json)")

    sc = sub.add_parser("score", help="fit a detector on a dataset's train split and score it on another split")
    sc.add_argument("--detector", required=True, metavar="NAME|module:Class",
                    help="a registered short name (entry-point group ema_env.detectors) or module:Class")
    sc.add_argument("--dataset", required=True, type=Path, metavar="DIR", help="generated dataset folder")
    sc.add_argument("--split", default="test", help="split to score (default test)")
    sc.add_argument("--protocol", default="standard", help="scoring profile (default standard)")
    sc.add_argument("--out", required=True, type=Path, metavar="DIR", help="report folder")

    card = sub.add_parser("card", help="write the dataset card of a generated dataset")
    card.add_argument("dir", type=Path, metavar="DIR", help="dataset folder (holding manifest.json)")
    card.add_argument("--out", required=True, type=Path, metavar="FILE", help="card file, e.g. datasets/NAME.md")

    from ema_env.envs import ENV_IDS

    exp = sub.add_parser("export-minari", help="record env episodes under a policy as a Minari dataset "
                         "(fault labels in the infos)")
    exp.add_argument("dataset_id", metavar="DATASET_ID", help="Minari dataset id, (namespace/)name-vN, "
                     "e.g. ema/fd-zero-v0")
    exp.add_argument("--env", default=ENV_IDS[0], choices=ENV_IDS, metavar="ID",
                     help=f"environment id, one of {', '.join(ENV_IDS)} (default {ENV_IDS[0]})")
    exp.add_argument("--episodes", type=_positive_int, default=10, metavar="N", help="number of episodes (default 10)")
    exp.add_argument("--policy", default="zero", choices=("zero", "random"),
                     help="zero: always healthy / no torque correction; random: seeded action samples (default zero)")
    exp.add_argument("--seed", type=_non_negative_int, default=0, metavar="S",
                     help="episode k is reset with seed S + k (default 0)")
    exp.add_argument("--duration-s", type=_positive_float, default=None, metavar="T",
                     help="episode length [s] (default: the environment's, 10 s)")
    exp.add_argument("--data-path", type=Path, default=None, metavar="DIR",
                     help="Minari datasets folder (default: $MINARI_DATASETS_PATH, else ~/.minari/datasets)")
    return parser


# ---------------------------------------------------------------------------------------------------

def _fmt(value: float, scale: float, digits: int = 4) -> str:
    if value is None or not math.isfinite(value):
        return "n/a"
    return f"{value * scale:.{digits}g}"


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from ema_env.reproduce import run_reproduction

    try:
        res = run_reproduction(args.out, make_figures=not args.no_figures)
    except ImportError as exc:
        print(f"ema-env reproduce: {exc}", file=sys.stderr)
        return 1
    out = sys.stdout
    print(f"ema-env {res['ema_env_version']}: results in {args.out}", file=out)
    print("\nFigs. 15-16: 10 mm step at 0.1 s, 10 kN load at 1 s", file=out)
    print(f"  {'level':<11}{'overshoot':>11}{'settle 2%':>11}{'torque sat.':>13}{'err before':>12}"
          f"{'err after':>11}", file=out)
    print(f"  {'':<11}{'[mm]':>11}{'[s]':>11}{'[s]':>13}{'[mm]':>12}{'[mm]':>11}", file=out)
    for level, m in res["fig15_16"].items():
        print(f"  {level:<11}{_fmt(m['overshoot_m'], 1e3):>11}{_fmt(m['settling_time_s'], 1):>11}"
              f"{_fmt(m['torque_saturated_s'], 1):>13}{_fmt(m['steady_error_before_load_m'], 1e3):>12}"
              f"{_fmt(m['steady_error_after_load_m'], 1e3):>11}", file=out)
    m17 = res["fig17"]
    print("\nFig. 17: trapezoid 50 mm at 125 mm/s, load 0 -> 15 kN (advanced)", file=out)
    print(f"  motor work {_fmt(m17['motor_work_j'], 1)} J, friction loss {_fmt(m17['friction_loss_j'], 1)} J, "
          f"damping loss {_fmt(m17['damping_loss_j'], 1)} J, friction share of MPT losses "
          f"{_fmt(m17['friction_share_of_losses'], 100, 6)} %, balance residual "
          f"{_fmt(m17['balance_residual_j'], 1, 3)} J", file=out)
    print("\nFig. 18A: backlash / preload (full)", file=out)
    print(f"  {'case':<13}{'x0 [mm]':>9}{'v rms [mm/s]':>14}{'x p-p [um]':>12}{'speed sign ch.':>16}"
          f"{'final err [um]':>16}", file=out)
    for key, m in res["fig18a"].items():
        print(f"  {key:<13}{_fmt(m['x0_m'], 1e3):>9}{_fmt(m['surface_velocity_rms_unloaded_m_s'], 1e3):>14}"
              f"{_fmt(m['surface_position_ptp_unloaded_m'], 1e6):>12}"
              f"{m['motor_speed_sign_changes_unloaded']:>16.0f}{_fmt(m['final_position_error_m'], 1e6):>16}",
              file=out)
    print("\nFig. 18B: 50 kN jam (full)", file=out)
    print(f"  {'onset [s]':<11}{'speed [mm/s]':>14}{'travel to lock [um]':>21}{'time to lock [ms]':>19}"
          f"{'rotor drift [um]':>18}", file=out)
    for key, m in res["fig18b"].items():
        if key == "healthy":
            continue
        print(f"  {m['onset_s']:<11g}{_fmt(m['surface_speed_at_onset_m_s'], 1e3):>14}"
              f"{_fmt(m['surface_travel_after_onset_m'], 1e6):>21}{_fmt(m['time_to_lock_s'], 1e3):>19}"
              f"{_fmt(m['rotor_drift_after_lock_m'], 1e6):>18}", file=out)
    if res["figures"]:
        print(f"\nfigures: {', '.join(res['figures'])}", file=out)
    return 0


def _write_trajectory(traj, path: Path, meta: dict[str, object]) -> None:
    """Write all channels (with ``t_s``) as CSV (header = channel names) or NPZ (plus energies and meta)."""
    data = traj.as_dict()
    suffix = path.suffix.lower()
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".csv":
        names = list(data)
        table = np.column_stack([data[n] for n in names])
        np.savetxt(path, table, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    else:
        energies = {f"energy_{k}": np.asarray(v) for k, v in traj.energy.items()}
        np.savez(path, **data, **energies, **{f"meta_{k}": np.asarray(v) for k, v in meta.items()})


def _cmd_simulate(args: argparse.Namespace) -> int:
    import ema_env
    from ema_env.missions import step

    if args.out.suffix.lower() not in (".csv", ".npz"):
        raise _ArgumentError(f"--out must end in .csv or .npz, got {str(args.out)!r}")
    if (args.jam_n is None) != (args.jam_onset_s is None):
        raise _ArgumentError("--jam-n and --jam-onset-s go together")
    faults = []
    if args.jam_n is not None:
        if args.level != "full":
            raise _ArgumentError(f"a jam needs --level full, got --level {args.level}")
        faults.append(ema_env.Jam(args.jam_onset_s, args.jam_n))
    params = ema_env.EMAParams.paper()
    try:
        if args.backlash_m is not None:
            params = params.replace(**{"mpt.backlash_m": args.backlash_m})
        traj = ema_env.simulate(level=args.level, duration_s=args.duration_s,
                                position_command_m=step(args.step_m, args.step_time_s),
                                external_force_n=step(args.load_n, args.load_time_s), faults=faults,
                                params=params, ambient_temperature_degc=args.ambient_degc,
                                output_rate_hz=args.output_rate_hz)
    except ema_env.SimulationDiverged as exc:
        print(f"ema-env simulate: {exc}", file=sys.stderr)
        return 1
    except ValueError as exc:
        raise _ArgumentError(str(exc)) from None
    meta = {"level": args.level, "ema_env_version": ema_env.__version__, "step_m": args.step_m,
            "step_time_s": args.step_time_s, "load_n": args.load_n, "load_time_s": args.load_time_s,
            "jam_n": args.jam_n if args.jam_n is not None else 0.0,
            "jam_onset_s": args.jam_onset_s if args.jam_onset_s is not None else math.inf,
            "backlash_m": params.mpt.backlash_m, "ambient_degc": args.ambient_degc}
    _write_trajectory(traj, args.out, meta)
    x = traj["x_surface_m"]
    print(f"wrote {traj.t_s.size} samples x {len(traj.channel_names) + 1} columns to {args.out} "
          f"(level {args.level}; final surface position {x[-1] * 1e3:.4f} mm, energy balance residual "
          f"{traj.energy['balance_residual_j']:.3g} J)")
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    import ema_env

    params = ema_env.EMAParams.paper()
    print(f"ema-env {ema_env.__version__}: flight-control EMA simulator after Fu, Mare & Fu (2016)")
    print("\nlevels:")
    for name, level in ema_env.LEVELS.items():
        print(f"  {name:<11} {level.description}")
    print("\nparameters (EMAParams.paper()):")
    for group in dataclasses.fields(params):
        sub = getattr(params, group.name)
        print(f"  {group.name}:")
        for f in dataclasses.fields(sub):
            value = getattr(sub, f.name)
            text = ", ".join(f"{v:g}" for v in value) if isinstance(value, tuple) else f"{value:g}"
            print(f"    {f.name:<40} {text:<14} [{unit_of(f.name)}]")
    derived = {"screw_ratio_m_per_rad": params.mpt.screw_ratio_m_per_rad,
               "reflected_rotor_mass_kg": params.mpt.reflected_rotor_mass_kg,
               "moving_mass_kg": params.moving_mass_kg, "max_force_n": params.max_force_n,
               "max_speed_m_s": params.max_speed_m_s, "preload_force_n": params.mpt.preload_force_n}
    print("  derived:")
    for name, value in derived.items():
        unit = "m/rad" if name == "screw_ratio_m_per_rad" else unit_of(name)
        print(f"    {name:<40} {value:<14.6g} [{unit}]")
    print(f"\nchannels ({len(ema_env.CHANNELS)}, SI units from the suffix):")
    for name in ema_env.CHANNELS:
        print(f"  {name:<28} [{unit_of(name)}]")
    return 0


def _dataset_command(command: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """A command of the dataset engine: a one-line error when pyarrow is missing, and a bad recipe or an
    invalid dataset reported on stderr with status 1."""

    @functools.wraps(command)
    def run(args: argparse.Namespace) -> int:
        try:
            from ema_env.data import store
        except ImportError as exc:
            print(f"ema-env {args.command}: needs pyarrow: pip install 'ema-env[data]' ({exc})", file=sys.stderr)
            return 1
        try:
            return command(args)
        except (ValueError, store.DatasetError) as exc:
            print(f"ema-env {args.command}: {exc}", file=sys.stderr)
            return 1

    return run


@_dataset_command
def _cmd_generate(args: argparse.Namespace) -> int:
    from ema_env.data.generate import generate
    from ema_env.data.recipe import load_recipe, recipe_path

    path = recipe_path(args.recipe)
    recipe = load_recipe(path)
    if args.episodes is not None:
        recipe = recipe.with_episodes(args.episodes)
    manifest = generate(recipe, args.out, workers=args.workers, scheduler=args.scheduler, overwrite=args.overwrite,
                        progress=not args.no_progress, recipe_text=path.read_text())
    episodes = sum(split["episodes"] for split in manifest["splits"].values())
    print(f"{args.out}: {manifest['name']}, {episodes} episodes, {len(manifest['files'])} files "
          f"(recipe {manifest['recipe_hash'][:12]}); check it with 'ema-env verify {args.out}'")
    return 0


@_dataset_command
def _cmd_score(args: argparse.Namespace) -> int:
    import ema_env.data
    from ema_env.scoring import PROFILES, fit_detector, score
    from ema_env.scoring.report import resolve_detector, write_report

    if args.protocol not in PROFILES:
        raise ValueError(f"--protocol must be one of {', '.join(sorted(PROFILES))}, got {args.protocol!r}")
    detector_class = resolve_detector(args.detector)
    scored = ema_env.data.load(args.dataset, split=args.split)       # checks every file of the dataset once
    detector = fit_detector(detector_class(), args.dataset, verify=False)
    report = score(detector, scored, protocol=args.protocol)
    paths = write_report(report, args.out)
    print(f"{report['detector']} on {report['dataset']} ({args.split}): score {report['score']:.1f}; "
          f"report in {paths['md']}")
    return 0


@_dataset_command
def _cmd_quickstart(args: argparse.Namespace) -> int:
    import importlib.util
    import json

    from ema_env.data.generate import generate
    from ema_env.data.recipe import load_recipe, recipe_path
    from ema_env.scoring.leaderboard import BASELINES, leaderboard_markdown, run_leaderboard, write_leaderboard_figures

    path = recipe_path("ema-fdi-mini")
    root = args.out / "ema-fdi-mini"
    print(f"1/3 generating ema-fdi-mini into {root}")
    generate(load_recipe(path), root, workers=args.workers, progress=False, recipe_text=path.read_text())
    detectors = [d for d in BASELINES if d != "features" or importlib.util.find_spec("sklearn") is not None]
    skipped = [d for d in BASELINES if d not in detectors]
    print(f"2/3 fitting on train (thresholds from val) and scoring on test and test_shift: {', '.join(detectors)}")
    board = run_leaderboard(root, detectors, reports_dir=args.out / "reports",
                            progress=lambda line: print("   " + line))
    (args.out / "leaderboard.json").write_text(json.dumps(board, indent=2, default=float) + "\n")
    lines = ["# ema-env quickstart: the baseline detectors on ema-fdi-mini", "",
             "ema-fdi-mini is the 30-episode smoke-test dataset: the intervals are wide. The leaderboard on "
             "ema-fdi-v0 is `benchmarks/leaderboard.py`.", "", leaderboard_markdown(board)]
    if skipped:
        lines += [f"Not run (scikit-learn missing: pip install 'ema-env[ml]'): {', '.join(skipped)}.", ""]
    try:
        figures = write_leaderboard_figures(board, args.out)
        lines += [f"![Scores]({figures['scores'].name})", "", f"![Recall per fault class]({figures['recall'].name})",
                  ""]
    except ImportError:
        lines += ["(Figures need matplotlib: pip install 'ema-env[plot]'.)", ""]
    lines += ["One report per detector and split, with its figures: "
              + ", ".join(f"[{r['detector']} {r['split']}](reports/{r['detector']}/{r['split']}/report.md)"
                          for r in board["rows"]), ""]
    (args.out / "report.md").write_text("\n".join(lines))
    print(f"3/3 wrote {args.out / 'report.md'}")
    return 0


@_dataset_command
def _cmd_card(args: argparse.Namespace) -> int:
    from ema_env.data.card import render_card

    args.out.write_text(render_card(args.dir))
    print(f"wrote {args.out}")
    return 0


@_dataset_command
def _cmd_verify(args: argparse.Namespace) -> int:
    from ema_env.data import store

    problems = store.verify(args.dir)
    if problems:
        for problem in problems:
            print(f"ema-env verify: {problem}", file=sys.stderr)
        print(f"ema-env verify: {args.dir}: INVALID, {len(problems)} problem(s)", file=sys.stderr)
        return 1
    n_files = len(store.read_manifest(args.dir)["files"])
    print(f"{args.dir}: OK ({n_files} files match manifest.json: sizes, SHA-256, Parquet row counts)")
    return 0


def _cmd_export_minari(args: argparse.Namespace) -> int:
    try:
        import minari  # noqa: F401
    except ImportError as exc:
        print(f"ema-env export-minari: needs minari: pip install 'ema-env[minari]' ({exc})", file=sys.stderr)
        return 1
    try:
        import pyarrow  # noqa: F401  (Minari's Arrow storage)
    except ImportError as exc:
        print(f"ema-env export-minari: needs pyarrow: pip install 'ema-env[minari,data]' ({exc})", file=sys.stderr)
        return 1
    from ema_env.data.minari_export import export_minari

    env_kwargs = {} if args.duration_s is None else {"duration_s": args.duration_s}
    try:
        dataset = export_minari(args.dataset_id, env_id=args.env, n_episodes=args.episodes, policy=args.policy,
                                seed=args.seed, env_kwargs=env_kwargs, data_path=args.data_path)
    except ValueError as exc:
        print(f"ema-env export-minari: {exc}", file=sys.stderr)
        return 1
    hint = "" if args.data_path is None else f" with MINARI_DATASETS_PATH={args.data_path.resolve()}"
    print(f"{dataset.storage.data_path.parent}: {args.dataset_id}, {dataset.total_episodes} episodes, "
          f"{dataset.total_steps} steps of {args.env} under the {args.policy} policy (seeds {args.seed}.."
          f"{args.seed + args.episodes - 1}); read it with minari.load_dataset({args.dataset_id!r}){hint}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ema-env`` with ``argv`` (default ``sys.argv[1:]``); return the exit status (2: bad arguments)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse reports errors (status 2) and --help (status 0) this way
        return int(exc.code) if isinstance(exc.code, int) else 2
    handlers = {"quickstart": _cmd_quickstart, "reproduce": _cmd_reproduce, "simulate": _cmd_simulate,
                "info": _cmd_info, "generate": _cmd_generate, "verify": _cmd_verify, "card": _cmd_card,
                "score": _cmd_score,
                "export-minari": _cmd_export_minari}
    try:
        return handlers[args.command](args)
    except _ArgumentError as exc:
        print(f"ema-env {args.command}: error: {exc} (see 'ema-env {args.command} --help')", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
