"""schemathesis over ``/openapi.json`` of a live server: every operation, every check (no 5xx;
responses match the documented status codes, content types, headers and schemas;
schema-invalid requests are refused; schema-valid requests are accepted; deleted resources
stay gone; the stateful phase follows the OpenAPI links, whose targets are JSON), with 0
failures.

``positive_data_acceptance`` (ST202, "schema-valid request rejected") runs too: the schema
states what it can (region ids as an enum of the regions served, vehicle map references as an
enum of the bundled maps, the ``strategies`` query's pattern, the progress report's position as
a one-of, the cursor's alphabet, profile bounds), and the refusals no schema can express -- a
region without a DEM, a point outside the region, the same origin and destination, a SOC
outside the plan's vehicle window, a vehicle id that is not stored, a cursor or trace strategy
that is not the listing's or the plan's -- are declared as expected 422s of the operations that
make them (tests/app/schemathesis.toml). The hook ``semantic_refusals_only``
(tests/app/schemathesis_hooks.py) checks that each such refusal names one of those reasons;
one open gap is listed there (``KNOWN_GAPS``: the DP's ``terminal`` option).

The operations run in two groups, one test class each (pytest-xdist's ``loadscope`` gives each
class its own worker): the plans and jobs, whose stateful phase follows the plan links, and the
rest. Each group gets its own server.

Runs the ``schemathesis`` command line (its pytest plugin does not load under pytest 9). The
servers run with small DP limits so that random inputs stay cheap.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from tests.app.conftest import ROOT, LiveServer

HERE = Path(__file__).resolve().parent
CONFIG = HERE / "schemathesis.toml"
HOOKS = HERE / "schemathesis_hooks.py"
PLANS = "^/v1/(plans|jobs)"


def _run(tmp_path: Path, group: str, select: list[str]) -> None:
    server = LiveServer(
        tmp_path / "plans.sqlite",
        PHEV_DP_MAX_CELLS="300000",
        PHEV_JOB_THRESHOLD_CELLS="100000",
        PHEV_MAX_PROFILE_POINTS="5000",
    ).start()
    st = Path(sys.executable).with_name("schemathesis")
    try:
        out = subprocess.run(
            [
                str(st),
                "--config-file",
                str(CONFIG),
                "run",
                server.url + "/openapi.json",
                *select,
                "--checks",
                "all",
                "--max-examples",
                "25",
                "--seed",
                "1",
                "--request-timeout",
                "60",
                "--suppress-health-check",
                "all",
            ],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=600,
            env={**os.environ, "SCHEMATHESIS_HOOKS": str(HOOKS), "NO_COLOR": "1"},
        )
    finally:
        server.stop()
    report = out.stdout[-6000:] + out.stderr[-2000:]
    (ROOT / "ci-artifacts").mkdir(exist_ok=True)
    (ROOT / "ci-artifacts" / f"schemathesis-{group}.txt").write_text(
        out.stdout + out.stderr, encoding="utf-8"
    )
    assert out.returncode == 0, report
    assert "No issues found" in out.stdout or " passed" in out.stdout, report


class TestPlans:
    def test_every_plan_and_job_operation_conforms(self, tmp_path):
        _run(tmp_path, "plans", ["--include-path-regex", PLANS])


class TestTheRest:
    def test_every_other_operation_conforms(self, tmp_path):
        _run(tmp_path, "rest", ["--exclude-path-regex", PLANS])
