"""The README's "Python API" block runs as written (from the repository root) and prints what
it says; its numbers agree with the CLI's (tests/app/test_vehicles_command.py, docs/VEHICLE.md)."""

from __future__ import annotations

import contextlib
import io
import re

from tests.app.conftest import ROOT


def _block() -> str:
    text = (ROOT / "README.md").read_text()
    after = text.split("<!-- python-api -->", 1)[1]
    return re.search(r"```python\n(.*?)```", after, re.S).group(1)


def test_readme_python_api_runs(monkeypatch):
    monkeypatch.chdir(ROOT)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(_block(), "README.md:python-api", "exec"), {})  # noqa: S102 -- the README's own code
    lines = out.getvalue().splitlines()
    base = float(re.search(r"UDDS x6: ([\d.]+) g", lines[0]).group(1))
    light = float(re.search(r"1,700 kg: ([\d.]+) g", lines[1]).group(1))
    assert light < base
    assert "'node_share'" in lines[2]
    km = float(re.match(r"([\d.]+) km", lines[3]).group(1))
    assert 5 < km < 15 and "A-ECMS" in lines[3]
