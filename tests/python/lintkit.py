"""Shared by the tests of the lint scripts (tests/lint/): run one on a tree, plant files in a
scratch tree."""
import subprocess
import sys
from pathlib import Path
from typing import Dict


def run_lint(script: Path, root: Path, *args: str) -> subprocess.CompletedProcess:
    """The lint script over root (--root), with its output captured."""
    return subprocess.run([sys.executable, str(script), "--root", str(root), *args], capture_output=True, text=True)


def plant(root: Path, files: Dict[str, str]) -> None:
    """Writes each relative path's text under root, making the folders."""
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
