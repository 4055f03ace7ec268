"""Check realized drives (simcore/velocity/realize.py) against the recorded traces' statistics.

Prints, and writes into docs/VELOCITY.md between the ``BEGIN REALIZED`` / ``END REALIZED``
markers: the fit of the spreads to the traces (simcore/velocity/realize_fit.py), then the
statistics of the predicted drive and of N realized drives (one pass each) of the thesis's 315
North route and two more Columbus routes, beside the recorded traces' range.

    .venv/bin/python bench/validate_realize.py [--realizations 50] [--no-write]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.validate_velocity import (  # noqa: E402
    ACKERMAN,
    BROADWAY,
    COLUMNS,
    KINNEAR,
    header,
    joined_profile,
    row,
)
from simcore.cycle_stats import cycle_statistics  # noqa: E402
from simcore.cycles import list_cycles, load_cycle  # noqa: E402
from simcore.velocity import predict_velocity  # noqa: E402
from simcore.velocity.realize import DriveVariability, realize_trip  # noqa: E402
from simcore.velocity.realize_fit import trace_variability_fit  # noqa: E402

DOC = Path(__file__).resolve().parents[1] / "docs" / "VELOCITY.md"
BEGIN = "<!-- BEGIN REALIZED (bench/validate_realize.py) -->"
END = "<!-- END REALIZED -->"

#: (label, points, cost): the validation's own routes (bench/validate_velocity.py)
ROUTES = [
    ("315 North, thesis route (via Ackerman Rd)", [KINNEAR, ACKERMAN, BROADWAY], "distance"),
    ("OSU campus → downtown", [(40.0016, -83.0197), (39.9612, -82.9988)], "time"),
    ("Grandview → German Village", [(39.9800, -83.0450), (39.9450, -82.9950)], "time"),
]


def mean_row(label: str, stats: list[dict]) -> str:
    """One row of the mean of each statistic over the realizations."""
    keys = stats[0].keys()
    mean = {k: float(np.mean([s[k] for s in stats])) for k in keys}
    return row(label, mean)


def sd_row(label: str, stats: list[dict]) -> str:
    keys = stats[0].keys()
    sd = {k: float(np.std([s[k] for s in stats], ddof=1)) for k in keys}
    return row(label, sd)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--realizations", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    fit = trace_variability_fit()
    v = DriveVariability()
    out = [
        "### The fit of the spreads (simcore/velocity/realize_fit.py)",
        "",
        f"From the {fit['traces']} bundled recorded traces (CMAP 2007 ×4, TSDC 42648): "
        f"{fit['launches']} launches, {fit['brakings']} stops, {fit['cruise_samples']} cruise samples.",
        "",
        "| quantity | fitted | default in DriveVariability |",
        "|---|---:|---:|",
        f"| launch strength, sd of ln (a / a_typical(v)) | {fit['accel_log_sd']:.3f} | {v.accel_log_sd} |",
        f"| braking rate into a stop, sd of ln | {fit['decel_log_sd']:.3f} | {v.decel_log_sd} |",
        f"| cruise speed, sd of ln (v / cruise mean) | {fit['cruise_log_sd']:.4f} | {v.cruise_log_sd} |",
        f"| cruise deviation, correlation length [m] | {fit['cruise_corr_m']:.0f} | {v.cruise_corr_m:g} |",
        f"| (level, not used) median launch strength [-] | {fit['launch_strength_median']:.2f} | 1 (preset) |",
        f"| (level, not used) median braking rate [m/s²] | {fit['braking_rate_median_mps2']:.2f} | preset decel |",
        "",
        f"### Realized drives ({args.realizations} per route, seed {args.seed}, typical driver, one pass)",
        "",
    ]
    out += header("drive")
    traces = [c for c in list_cycles() if c["kind"] == "trace"]
    for c in traces:
        out.append(
            row(c["name"].replace("trace:", "trace: "), cycle_statistics(load_cycle(c["name"])))
        )
    from gis.regions import load_region

    region = load_region("columbus")
    for label, points, cost in ROUTES:
        road = joined_profile(region, points, cost)
        pred = predict_velocity(**road, seed=None)
        out.append(row(f"{label} · predicted", cycle_statistics(pred)))
        stats = [
            cycle_statistics(realize_trip(road, args.seed, i)[0].cycle)
            for i in range(args.realizations)
        ]
        out.append(mean_row(f"{label} · realized, mean", stats))
        out.append(sd_row(f"{label} · realized, sd", stats))
    out.append("")
    out.append(f"(columns as above: {', '.join(c[0] for c in COLUMNS)})")
    text = "\n".join(out)
    print(text)
    if not args.no_write:
        doc = DOC.read_text(encoding="utf-8")
        if BEGIN in doc and END in doc:
            head, rest = doc.split(BEGIN, 1)
            tail = rest.split(END, 1)[1]
        else:
            head, tail = doc.rstrip("\n") + "\n\n", "\n"
        DOC.write_text(head + BEGIN + "\n\n" + text + "\n\n" + END + tail, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
