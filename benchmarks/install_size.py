"""Size of a core-only install of beaksense against the full one (``[all]``).

Runs ``pip install --target DIR`` twice into temporary directories (the core: NumPy,
SciPy and click; then ``.[all]``) and writes the sizes (``du -sk``) to a markdown file.
Needs network access to the package index; takes a few minutes.

    python benchmarks/install_size.py --out benchmarks/install_size.md
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def install_size_kib(spec: str) -> tuple[int, list[str]]:
    """KiB used by ``pip install --target`` of ``spec``, and the top-level packages."""
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(
            [sys.executable, "-m", "pip", "install", "--quiet", "--target", tmp, spec],
            check=True,
        )
        out = subprocess.run(["du", "-sk", tmp], check=True, capture_output=True, text=True)
        names = sorted(p.name for p in Path(tmp).iterdir() if not p.name.endswith("-info"))
        return int(out.stdout.split()[0]), names


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "install_size.md")
    args = parser.parse_args()
    rows = []
    for label, spec in (("core", str(ROOT)), ("all extras", f"{ROOT}[all]")):
        print(f"installing {label} ...", file=sys.stderr)
        kib, names = install_size_kib(spec)
        rows.append((label, kib, names))
    core = rows[0][1]
    lines = [
        "# Install size: core against all extras",
        "",
        "`pip install --target DIR` of the project, measured with `du -sk`"
        " (`python benchmarks/install_size.py`).",
        "",
        "| install | size | × core | top-level packages |",
        "|---|---|---|---|",
    ]
    for label, kib, names in rows:
        pkgs = ", ".join(n for n in names if not n.startswith(("_", ".")) and n != "bin")
        lines.append(f"| {label} | {kib / 1024:.1f} MiB | {kib / core:.1f} | {pkgs} |")
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
