"""Docker cannot run here: check the Dockerfile and compose file for what they must hold,
and that the settings table of docs/API.md lists every setting."""

from __future__ import annotations

import yaml

from tests.app.conftest import ROOT


def test_dockerfile():
    text = (ROOT / "docker/Dockerfile").read_text()
    assert text.splitlines()[[i for i, line in enumerate(text.splitlines()) if line.startswith("FROM")][0]] \
        .startswith("FROM python:3.11-slim")
    assert "\nUSER phev" in text and "useradd" in text
    assert "HEALTHCHECK" in text and "/healthz" in text
    for folder in ("app", "gis", "simcore", "research"):
        assert f"COPY {folder} ./{folder}" in text
    assert '"phev-planner", "serve"' in text


def test_compose():
    spec = yaml.safe_load((ROOT / "docker/compose.yaml").read_text())
    api = spec["services"]["api"]
    assert api["build"]["dockerfile"] == "docker/Dockerfile"
    assert any(v.startswith("plan-store:") for v in api["volumes"]) and "plan-store" in spec["volumes"]
    assert api["environment"]["PHEV_STORE_PATH"].startswith("/data/")


def test_settings_table_lists_every_setting():
    from app.settings import Settings

    doc = (ROOT / "docs/API.md").read_text()
    for name in Settings.model_fields:
        assert f"| `{name}` | `PHEV_{name.upper()}` |" in doc, name


def test_compose_has_dask_services_for_sweeps():
    spec = yaml.safe_load((ROOT / "docker/compose.yaml").read_text())
    sched, worker = spec["services"]["dask-scheduler"], spec["services"]["dask-worker"]
    assert sched["profiles"] == ["dask"] and worker["profiles"] == ["dask"]
    assert sched["ports"] == ["127.0.0.1:8786:8786"]  # loopback only
    assert "tcp://dask-scheduler:8786" in worker["command"]
    # one image for scheduler and workers: the API's Dockerfile with the "sweep" extra
    assert worker["image"] == sched["image"] != spec["services"]["api"]["image"]
    assert sched["build"]["dockerfile"] == spec["services"]["api"]["build"]["dockerfile"]
    assert sched["build"]["args"]["EXTRAS"] == "[sweep]"
    assert "args" not in spec["services"]["api"]["build"]  # the service image has no extra
    dockerfile = (ROOT / "docker/Dockerfile").read_text()
    assert 'ARG EXTRAS=""' in dockerfile and 'pip install ".${EXTRAS}"' in dockerfile
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert any(r.startswith("dask[distributed]") for r in extras["sweep"])
