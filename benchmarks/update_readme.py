"""Write the speed and leaderboard tables of the top-level README and of benchmarks/README.md from the benchmarks' JSON
results.

Run after ``benchmarks/kernel_speed.py``, ``benchmarks/env_speed.py``, ``benchmarks/cold_start.py``,
``benchmarks/dataset_speed.py`` and ``benchmarks/leaderboard.py``; it replaces what stands between the
``<!-- NAME:start -->`` and ``<!-- NAME:end -->`` markers of both files with the table each script renders
from its own result file, so the README quotes only measured numbers.
A section whose result file does not exist yet is left as it is (with a note on stdout).

    python benchmarks/update_readme.py                      # every section
    python benchmarks/update_readme.py cold_start env_speed # only these
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Sequence

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

import cold_start  # noqa: E402
import dataset_speed  # noqa: E402
import env_speed  # noqa: E402
import kernel_speed  # noqa: E402
import leaderboard  # noqa: E402

SECTIONS = {
    "kernel_speed": (ROOT / "benchmarks" / "results" / "kernel_speed.json", kernel_speed.render_table),
    "env_speed": (ROOT / "benchmarks" / "results" / "env_speed.json", env_speed.render_table),
    "cold_start": (ROOT / "benchmarks" / "results" / "cold_start.json", cold_start.render_table),
    "dataset_speed": (ROOT / "benchmarks" / "results" / "dataset_speed.json", dataset_speed.render_table),
    "leaderboard": (leaderboard.RESULT, leaderboard.render_table),
}


def update(readme: Path = ROOT / "README.md", names: Sequence[str] | None = None) -> None:
    """Replace each marked section of ``readme`` (those of ``names``, default all) with the table rendered
    from its JSON result; skip, with a note, a section whose JSON does not exist."""
    text = readme.read_text()
    for name, (result_path, render) in SECTIONS.items():
        if names is not None and name not in names:
            continue
        if not result_path.exists():
            print(f"{readme.name}: section {name} left as it is ({result_path.relative_to(ROOT)} does not exist)")
            continue
        table = render(json.loads(result_path.read_text())).strip()
        pattern = re.compile(rf"(<!-- {name}:start -->\n).*?(<!-- {name}:end -->)", re.S)
        if not pattern.search(text):
            raise SystemExit(f"{readme} has no <!-- {name}:start --> … <!-- {name}:end --> markers")
        text = pattern.sub(lambda m: m.group(1) + table + "\n" + m.group(2), text)
    readme.write_text(text)


#: The files whose marked sections are written.
READMES = (ROOT / "README.md", ROOT / "benchmarks" / "README.md")

if __name__ == "__main__":
    wanted = sys.argv[1:] or None
    unknown = sorted(set(wanted or ()) - set(SECTIONS))
    if unknown:
        raise SystemExit(f"unknown sections {unknown}; known: {sorted(SECTIONS)}")
    for path in READMES:
        update(path, wanted)
