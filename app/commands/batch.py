"""``phev-planner batch TRIPS.csv``: plan a fleet's trips at once, as ``POST /v1/batches`` does.

TRIPS.csv has a header line and one trip per line. Columns (only the first four are
required; the limits are the API's: at most 1,000 trips, 10 via points, 8 strategies)::

    origin_lat,origin_lon,destination_lat,destination_lon   the trip's ends [deg]
    via           optional: "lat,lon;lat,lon" [deg], in order (quoted: it holds commas)
    vehicle       optional: vehicle id (default challenge_x_phev)
    soc_init      optional: initial SOC [-], a fraction (default the vehicle's upper bound)
    strategies    optional: "ev_cs;aecms" (default --strategies)
    trip_id       optional: your label, echoed in the output

A trip that cannot be planned (a point off every region's map, an unknown vehicle, an SOC
outside the vehicle's window, a line that does not parse) is an error line with its problem
type; the others are planned. Output: ``--csv`` (default; one line per trip and strategy,
the columns of ``GET /v1/batches/{id}/results.csv``), ``--json`` (the API's rows) or
``--parquet`` (needs ``-o``), to stdout or ``-o FILE``. The trips run on ``--workers``
processes (default: the cores; 0 = in this process), or on a Dask cluster's workers
(``--scheduler tcp://host:8786``), with a progress bar on stderr.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from typing import Any

from app.commands._help import description
from app.errors import UserError

COLUMNS = (
    "trip_id",
    "origin_lat",
    "origin_lon",
    "destination_lat",
    "destination_lon",
    "via",
    "vehicle",
    "soc_init",
    "strategies",
)
REQUIRED = ("origin_lat", "origin_lon", "destination_lat", "destination_lon")


class BatchFileError(UserError):
    """A trips file that cannot be read as a whole (a missing column, too many trips)."""


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "batch",
        help="plan many trips from a CSV (CO2, fuel, grid kWh, end SOC per trip)",
        description=description(__doc__, last=None),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("trips", metavar="TRIPS.csv", help="the trips (columns above)")
    p.add_argument(
        "--strategies",
        default="ev_cs,aecms,dp",
        metavar="S[,S...]",
        help="strategies of trips that name none (default ev_cs,aecms,dp)",
    )
    p.add_argument("--region", help="region of every trip (default: each trip's points choose)")
    p.add_argument("--flat", action="store_true", help="no road grade")
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument(
        "--csv", dest="format", action="store_const", const="csv", help="CSV (default)"
    )
    fmt.add_argument("--json", dest="format", action="store_const", const="json", help="JSON rows")
    fmt.add_argument(
        "--parquet", dest="format", action="store_const", const="parquet", help="Parquet (needs -o)"
    )
    p.add_argument("-o", "--out", metavar="FILE", help="write here (default stdout)")
    p.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: cores; 0 = here)"
    )
    p.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="run the trips on this Dask scheduler's workers instead (needs the sweep extra)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run, format="csv")


def _split(text: str, sep: str) -> list[str]:
    return [x.strip() for x in text.split(sep) if x.strip()]


def parse_line(line: dict[str, str | None], strategies: list[str]) -> dict[str, Any]:
    """One CSV line as a :class:`app.schemas_batch.BatchTrip` body (raises ValueError)."""
    from app.schemas_batch import BatchTrip

    def cell(k: str) -> str:
        return (line.get(k) or "").strip()

    body: dict[str, Any] = {
        "origin": {"lat_deg": float(cell("origin_lat")), "lon_deg": float(cell("origin_lon"))},
        "destination": {
            "lat_deg": float(cell("destination_lat")),
            "lon_deg": float(cell("destination_lon")),
        },
    }
    if cell("trip_id"):
        body["trip_id"] = cell("trip_id")
    if cell("via"):
        pts = [_split(p, ",") for p in _split(cell("via"), ";")]
        if any(len(p) != 2 for p in pts):
            raise ValueError(f"via: give 'lat,lon;lat,lon', got {cell('via')!r}")
        body["via"] = [{"lat_deg": float(a), "lon_deg": float(b)} for a, b in pts]
    if cell("vehicle"):
        body["vehicle"] = cell("vehicle")
    if cell("soc_init"):
        body["soc_init"] = float(cell("soc_init"))
    body["strategies"] = _split(cell("strategies"), ";") or strategies
    return BatchTrip.model_validate(body).model_dump(mode="json")


def read_trips(path: str, strategies: list[str]) -> tuple[list[dict[str, Any]], dict[int, str]]:
    """The file's trips (each a BatchTrip body, or None for a line that does not parse) and,
    per bad line's index, the reason."""
    from pydantic import ValidationError

    from app.schemas_batch import MAX_TRIPS

    with open(path, newline="", encoding="utf-8-sig") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in REQUIRED if c not in (reader.fieldnames or [])]
        if missing:
            raise BatchFileError(
                f"{path}: missing column(s) {', '.join(missing)}; the header needs "
                f"{','.join(REQUIRED)} (optional: via, vehicle, soc_init, strategies, trip_id)"
            )
        lines = list(reader)
    if not lines:
        raise BatchFileError(f"{path}: no trips (a header line, then one trip per line)")
    if len(lines) > MAX_TRIPS:
        raise BatchFileError(f"{path}: {len(lines)} trips; at most {MAX_TRIPS} in one batch")
    trips: list[dict[str, Any]] = []
    bad: dict[int, str] = {}
    for i, line in enumerate(lines):
        try:
            trips.append(parse_line(line, strategies))
        except ValidationError as exc:
            e = exc.errors()[0]
            where = ".".join(str(p) for p in e["loc"])
            bad[i] = f"line {i + 2}: {where}: {e['msg']}" if where else f"line {i + 2}: {e['msg']}"
            trips.append({"trip_id": (line.get("trip_id") or None)})
        except ValueError as exc:
            bad[i] = f"line {i + 2}: {exc}"
            trips.append({"trip_id": (line.get("trip_id") or None)})
    return trips, bad


def run(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from app.schemas_batch import BatchRequest
    from app.services.batch import Progress, default_workers
    from app.services.fleet_batch import (
        error_row,
        problem,
        run_local,
        to_csv,
        to_parquet,
        trip_tasks,
    )
    from simcore.strategies import list_strategies

    if args.format == "parquet" and not args.out:
        raise BatchFileError("--parquet writes a binary file: give -o FILE.parquet")
    strategies = _split(args.strategies, ",")
    known = list_strategies()
    unknown = [x for x in strategies if x not in known]
    if unknown or not strategies:
        raise BatchFileError(
            f"--strategies: unknown {', '.join(unknown) or '(none given)'}; choose from {', '.join(known)}"
        )
    trips, bad = read_trips(args.trips, strategies)
    good = [(i, t) for i, t in enumerate(trips) if i not in bad]
    tasks: list[dict[str, Any]] = []
    if good:
        try:
            req = BatchRequest.model_validate(
                {
                    "trips": [t for _, t in good],
                    "strategies": strategies,
                    "region": args.region,
                    "use_grade": not args.flat,
                }
            )
        except ValidationError as exc:
            raise BatchFileError(f"--region: {exc.errors()[0]['msg']}") from None
        tasks = trip_tasks(req)
        for (i, _), t in zip(good, tasks, strict=True):
            t["index"] = i  # the file's order
    rows = [
        error_row(
            {"index": i, "trip_id": trips[i].get("trip_id")},
            problem("invalid-line", "Invalid line", msg, 400),
        )
        for i, msg in bad.items()
    ]
    workers = default_workers() if args.workers is None else max(0, args.workers)
    t0 = time.perf_counter()
    with Progress(len(trips), label="batch", enabled=not args.no_progress, unit="trips") as bar:
        bar.update(len(rows), len(rows))
        rows += run_local(
            tasks, min(workers, len(tasks)), progress=bar.update, scheduler=args.scheduler
        )
    rows.sort(key=lambda r: r["index"])
    elapsed = time.perf_counter() - t0
    failed = sum(r["status"] != "ok" for r in rows)
    if args.format == "parquet":
        data: bytes | str = to_parquet(rows)
    elif args.format == "json":
        data = json.dumps(rows, indent=1) + "\n"
    else:
        data = to_csv(rows)
    if args.out:
        mode = "wb" if isinstance(data, bytes) else "w"
        with open(args.out, mode) as fh:
            fh.write(data)
    else:
        sys.stdout.write(data if isinstance(data, str) else data.decode())
    print(
        f"batch: {len(rows) - failed} of {len(rows)} trips planned, {failed} error rows, "
        f"in {elapsed:.1f} s on "
        + (f"Dask {args.scheduler}" if args.scheduler else f"{workers or 'no'} worker process(es)")
        + (f"; written to {args.out}" if args.out else ""),
        file=sys.stderr,
    )
    for r in rows:
        if r["status"] != "ok":
            p = r["problem"] or {}
            print(
                f"  trip {r['index']} ({r.get('trip_id') or '-'}): {p.get('detail')}",
                file=sys.stderr,
            )
    return 0
