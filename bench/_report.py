"""Shared by the benchmarks: the machine line, replacing one marked section of
docs/benchmarks.md while keeping the others, and a git revision's tree to measure beside the
working tree."""

from __future__ import annotations

import os
import platform
import subprocess
import tempfile
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"


def machine() -> str:
    """CPU model (lscpu), core count and Python version."""
    model = platform.processor() or platform.machine() or "unknown"
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}"


def markers(name: str) -> tuple[str, str]:
    return f"<!-- {name} start -->", f"<!-- {name} end -->"


def write_section(name: str, section: str, doc: Path = DOC) -> None:
    """Put ``section`` (which starts and ends with the markers of ``name``) into ``doc``."""
    start, end = markers(name)
    text = doc.read_text(encoding="utf-8") if doc.exists() else "# Benchmarks\n"
    if start in text and end in text:
        head, rest = text.split(start, 1)
        text = head + section + rest.split(end, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n" + section + "\n"
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(text, encoding="utf-8")


def extract_revision(rev: str) -> Path:
    """The tree of git revision ``rev`` (``git archive``) in a temp folder, extracted once and
    reused by later runs (a stamp is written only after the whole archive is extracted)."""
    dest = Path(tempfile.gettempdir()) / f"phev-bench-base-{rev[:12]}"
    stamp = dest / ".phev-bench-extracted"
    if not stamp.exists():
        dest.mkdir(parents=True, exist_ok=True)
        arch = subprocess.run(
            ["git", "archive", rev], cwd=DOC.parents[1], capture_output=True, check=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=arch, check=True)
        stamp.touch()
    return dest
