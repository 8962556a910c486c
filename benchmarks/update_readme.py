"""Write the speed tables of the top-level README and of benchmarks/README.md from the benchmarks' JSON
results.

Run after ``benchmarks/kernel_speed.py`` and ``benchmarks/env_speed.py``; it replaces what stands between
the ``<!-- NAME:start -->`` and ``<!-- NAME:end -->`` markers of both files with the table each script
renders from its own result file, so the README quotes only measured numbers.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

import env_speed  # noqa: E402
import kernel_speed  # noqa: E402

SECTIONS = {
    "kernel_speed": (ROOT / "benchmarks" / "results" / "kernel_speed.json", kernel_speed.render_table),
    "env_speed": (ROOT / "benchmarks" / "results" / "env_speed.json", env_speed.render_table),
}


def update(readme: Path = ROOT / "README.md") -> None:
    """Replace each marked section of ``readme`` with the table rendered from its JSON result."""
    text = readme.read_text()
    for name, (result_path, render) in SECTIONS.items():
        table = render(json.loads(result_path.read_text())).strip()
        pattern = re.compile(rf"(<!-- {name}:start -->\n).*?(<!-- {name}:end -->)", re.S)
        if not pattern.search(text):
            raise SystemExit(f"{readme} has no <!-- {name}:start --> … <!-- {name}:end --> markers")
        text = pattern.sub(lambda m: m.group(1) + table + "\n" + m.group(2), text)
    readme.write_text(text)


#: The files whose marked sections are written.
READMES = (ROOT / "README.md", ROOT / "benchmarks" / "README.md")

if __name__ == "__main__":
    for path in READMES:
        update(path)
