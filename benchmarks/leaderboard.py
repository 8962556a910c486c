"""The detector leaderboard on ema-fdi-v0: every baseline fitted on train (thresholds from val), scored on
``test`` and ``test_shift`` separately, with the sanity rows, 95 % bootstrap intervals and the checks that
the benchmark discriminates (`ema_env.scoring.leaderboard`).

The dataset is generated from the built-in recipe into ``--dataset`` first if that folder holds none (or
resumed if it holds a partial one). Writes ``benchmarks/results/leaderboard.json`` (rows, checks, machine),
``benchmarks/results/leaderboard.md`` (the tables, also the README's ``leaderboard`` section through
``benchmarks/update_readme.py``), the figures ``docs/figures/leaderboard.png`` and
``docs/figures/class_recall.png``, and one report per detector and split under ``--reports``.

    python benchmarks/leaderboard.py --dataset runs/ema-fdi-v0            # about 2.5 min on 2 cores
    python benchmarks/leaderboard.py --dataset runs/ema-fdi-v0 --detectors never oracle residual
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from _machine import machine_info, write_result  # noqa: E402

RESULT = ROOT / "benchmarks" / "results" / "leaderboard.json"
TABLE = ROOT / "benchmarks" / "results" / "leaderboard.md"
FIGURES = ROOT / "docs" / "figures"


def render_table(result: dict) -> str:
    """The leaderboard's Markdown (the ``leaderboard`` section of the READMEs)."""
    from ema_env.scoring.leaderboard import leaderboard_markdown

    return leaderboard_markdown(result)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dataset", type=Path, default=ROOT / "runs" / "ema-fdi-v0",
                        help="ema-fdi-v0 folder (generated there if absent; default runs/ema-fdi-v0)")
    parser.add_argument("--reports", type=Path, default=ROOT / "runs" / "leaderboard",
                        help="folder of the per-detector reports (default runs/leaderboard)")
    parser.add_argument("--detectors", nargs="+", default=None, help="entry-point names (default: every baseline)")
    parser.add_argument("--workers", type=int, default=None, help="workers to generate the dataset")
    args = parser.parse_args(argv)

    import ema_env
    from ema_env.data import store
    from ema_env.data.generate import generate
    from ema_env.data.recipe import load_recipe, recipe_path
    from ema_env.scoring.leaderboard import BASELINES, run_leaderboard, write_leaderboard_figures

    start = time.perf_counter()
    path = recipe_path("ema-fdi-v0")
    if not (args.dataset / store.MANIFEST_NAME).exists():
        print(f"generating ema-fdi-v0 into {args.dataset}")
        generate(load_recipe(path), args.dataset, workers=args.workers, progress=True, recipe_text=path.read_text())
    board = run_leaderboard(args.dataset, args.detectors or BASELINES, reports_dir=args.reports)
    import numpy
    import sklearn

    board["meta"] = {**machine_info({"ema_env": ema_env.__version__, "numpy": numpy.__version__,
                                     "scikit-learn": sklearn.__version__}),
                     "total_runtime_s": time.perf_counter() - start}
    figures = write_leaderboard_figures(board, FIGURES)
    TABLE.write_text(render_table(board))
    write_result(board, RESULT, render_table, also=TABLE)
    print("figures: " + ", ".join(str(p) for p in figures.values()))
    failed = [k for k, c in board["checks"].items() if not c["passed"]]
    if failed:
        print("checks not passed: " + ", ".join(failed))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
