"""Type-check the README's Python examples with ``mypy --strict``: each ```python block becomes a
module of its own in a temporary folder (the examples are the public API a user meets first)."""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    if not blocks:
        print("README.md: no python examples found")
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for k, block in enumerate(blocks):
            path = Path(tmp) / f"readme_example_{k}.py"
            path.write_text(block)
            files.append(str(path))
        # The package's own config (ignore_missing_imports for scipy and friends) stays in force.
        command = [
            sys.executable,
            "-m",
            "mypy",
            "--strict",
            "--config-file",
            str(ROOT / "pyproject.toml"),
            *files,
        ]
        done = subprocess.run(command, cwd=tmp)
    print(f"README examples: {len(blocks)} blocks, mypy --strict exit {done.returncode}")
    return done.returncode


if __name__ == "__main__":
    sys.exit(main())
