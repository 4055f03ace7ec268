"""The eco velocity at 1 Hz (issue #25 item 5): in the plan's JSON on request, as CSV
(``trace.csv?strategy=eco``), on the velocity chart, one lap of a round trip on the eco chart."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from app.services.charts import eco_chart, velocity_chart
from app.services.reports import plan_units
from simcore.cycles import DriveCycle
from simcore.problem import TripProblem
from simcore.strategies import get_strategy
from simcore.vehicle import load_vehicle


@pytest.fixture(scope="module")
def eco_plan(client):
    from tests.app.conftest import SHORT_PLAN

    body = {
        **SHORT_PLAN,
        "strategies": ["ev_cs", "aecms"],
        "round_trips": 2,
        "full_velocity": True,
        "eco_velocity": {"time_slack": 0.05},
    }
    r = client.post("/v1/plans", json=body)
    assert r.status_code == 201, r.text
    return r.json()


def _csv(text: str) -> dict[str, np.ndarray]:
    rows = list(csv.reader(io.StringIO(text)))
    head, data = rows[0], np.array(rows[1:], dtype=float)
    return {name: data[:, i] for i, name in enumerate(head)}


def test_the_eco_csv_is_1_hz_and_replays_to_the_plans_eco_co2(client, eco_plan):
    p = eco_plan
    assert p["links"]["eco_trace"] == f"/v1/plans/{p['id']}/trace.csv?strategy=eco"
    r = client.get(p["links"]["eco_trace"])
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    cols = _csv(r.text)
    assert list(cols) == ["time_s", "distance_m", "speed_mps", "grade"]
    assert np.all(np.diff(cols["time_s"]) == 1.0)  # every second
    assert cols["time_s"][-1] == pytest.approx(p["eco"]["eco_time_s"], abs=1.0)
    # the distance is the speed's integral: the trapezoid of each second, exact at constant
    # acceleration; where the acceleration changes within a second (from at most 1.4 m/s^2
    # up to at most 1.5 m/s^2 down) it is off by at most (1.4 + 1.5) / 8 m
    ds = np.diff(cols["distance_m"])
    trap = 0.5 * (cols["speed_mps"][1:] + cols["speed_mps"][:-1])
    err = np.abs(ds - trap)
    assert np.max(err) <= (1.4 + 1.5) / 8 + 1e-3
    # (a median of |ds - trap| below 1 mm was asserted here while the eco profile cruised
    # smoothly. Since the rear motor stays off where its map would draw power (#23 item 6)
    # the eco DP alternates accelerations and glides from one 10 m segment to the next, that
    # is within a second, which a 1 Hz trapezoid cannot see: the median is 2.7 mm now and
    # says nothing about the CSV. The bound above still holds. See docs/VEHICLE.md.)
    assert cols["distance_m"][-1] == pytest.approx(
        p["eco"]["velocity"]["distance_m_total"], rel=1e-3
    )
    # the JSON, asked for in full, holds the same samples
    v = p["eco"]["velocity"]
    assert v["downsampled"] is False and len(v["time_s"]) == cols["time_s"].size
    np.testing.assert_allclose(v["speed_mps"], cols["speed_mps"], atol=1e-3)
    # replayed by each strategy (a fresh run on the CSV's cycle), the plan's eco CO2
    cyc = DriveCycle("eco csv", cols["time_s"], cols["speed_mps"], cols["grade"])
    veh = load_vehicle(p["options"]["vehicle"])
    pr = TripProblem.create(cyc, veh)
    for name in ("ev_cs", "aecms"):
        got = get_strategy(name).solve(pr).co2.co2_g
        want = p["eco"]["strategies"][name]["co2_g"]
        assert got == pytest.approx(want, rel=1e-3), name


def test_the_eco_csv_of_a_plan_without_eco_is_refused(client):
    from tests.app.conftest import SHORT_PLAN

    pid = client.post("/v1/plans", json={**SHORT_PLAN, "strategies": ["ev_cs"]}).json()["id"]
    r = client.get(f"/v1/plans/{pid}/trace.csv?strategy=eco")
    assert r.status_code == 422 and "eco_velocity" in r.json()["detail"]


def test_the_charts_draw_the_eco_velocity(eco_plan):
    p = eco_plan
    u = plan_units(p, "si")
    fig = velocity_chart(p, u, "wide")
    eco = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "eco"]
    assert len(eco) == 1 and len(eco[0].get_xdata()) == len(p["eco"]["velocity"]["time_s"])
    ch = p["eco"]["chart"]
    assert ch["laps"] == 2
    lap_m = ch["lap_m"]
    assert lap_m == pytest.approx(p["trip"]["distance_m"] / 2, rel=0.01)
    assert max(ch["eco"]["distance_m"]) <= lap_m + 1e-6
    assert max(ch["eco"]["distance_m"]) >= lap_m - 20.0  # the whole first lap
    fig = eco_chart(p, u, "wide")
    assert "round trip 1 of 2" in fig.axes[0].get_title()
    assert fig.axes[0].get_xlim()[1] == pytest.approx(lap_m / 1000.0, rel=1e-6)


def test_the_report_has_an_eco_table(client, eco_plan):
    p = eco_plan
    html = client.get(p["links"]["report"] + "?units=si").text
    assert '<table id="eco">' in html
    table = html[
        html.index('<table id="eco">') : html.index("</table>", html.index('<table id="eco">'))
    ]
    for name in ("ev_cs", "aecms"):
        eco_kg = p["eco"]["strategies"][name]["co2_g"] / 1000.0
        assert f'<th scope="row">{name}</th>' in table and f"{eco_kg:.2f}" in table
    assert f"{p['links']['plan']}/trace.csv?strategy=eco" in html
