"""Docker cannot run here: check the Dockerfile and compose file for what they must hold,
and that the settings table of docs/API.md lists every setting."""

from __future__ import annotations

import yaml

from tests.app.conftest import ROOT


def test_dockerfile():
    text = (ROOT / "docker/Dockerfile").read_text()
    assert text.splitlines()[
        [i for i, line in enumerate(text.splitlines()) if line.startswith("FROM")][0]
    ].startswith("FROM python:3.11-slim")
    assert "\nUSER phev" in text and "useradd" in text
    assert "HEALTHCHECK" in text and "/healthz" in text
    for folder in ("app", "gis", "simcore", "research", "phev_errors", "phev_numba"):
        assert f"COPY {folder} ./{folder}" in text
    assert '"phev-planner", "serve"' in text


def test_settings_table_lists_every_setting():
    from app.settings import Settings

    doc = (ROOT / "docs/API.md").read_text()
    for name in Settings.model_fields:
        assert f"| `{name}` | `PHEV_{name.upper()}` |" in doc, name


def _compose() -> dict:
    return yaml.safe_load((ROOT / "docker/compose.yaml").read_text())


def test_compose_is_the_scale_out_deployment():
    svc = _compose()["services"]
    assert set(svc) == {"proxy", "api", "postgres", "dask-scheduler", "dask-worker"}
    api = svc["api"]
    assert api["build"]["dockerfile"] == "docker/Dockerfile"
    assert api["deploy"]["replicas"] >= 2
    env = api["environment"]
    assert env["PHEV_DATABASE_URL"].startswith("postgresql://phev:${PHEV_DB_PASSWORD:?")
    assert env["PHEV_DATABASE_URL"].endswith("@postgres:5432/phev")
    assert (
        env["PHEV_EXECUTOR"] == "dask" and env["PHEV_DASK_SCHEDULER"] == "tcp://dask-scheduler:8786"
    )
    assert api["depends_on"]["postgres"]["condition"] == "service_healthy"
    # only the proxy and the scheduler (for sweeps from the host) publish ports, on loopback
    published = {name: s.get("ports", []) for name, s in svc.items() if s.get("ports")}
    assert published == {
        "proxy": ["127.0.0.1:8000:8080"],
        "dask-scheduler": ["127.0.0.1:8786:8786"],
    }
    assert svc["dask-worker"]["deploy"]["replicas"] >= 2
    assert "tcp://dask-scheduler:8786" in svc["dask-worker"]["command"]


def test_compose_settings_are_real_settings():
    from app.settings import Settings

    for name in ("api",):
        for key in _compose()["services"][name]["environment"]:
            assert key.startswith("PHEV_") and key[5:].lower() in Settings.model_fields, key


def test_compose_postgres_keeps_its_data_and_reports_health():
    spec = _compose()
    pg = spec["services"]["postgres"]
    assert pg["image"].startswith("postgres:15")  # the major version the tests run against
    assert (
        any(v.startswith("pg-data:/var/lib/postgresql/data") for v in pg["volumes"])
        and "pg-data" in spec["volumes"]
    )
    assert "pg_isready" in pg["healthcheck"]["test"]
    assert pg["environment"]["POSTGRES_PASSWORD"].startswith(
        "${PHEV_DB_PASSWORD:?"
    )  # no default password


def test_one_image_with_dask_and_postgres_for_api_scheduler_and_workers():
    import tomllib

    svc = _compose()["services"]
    images = {svc[n]["image"] for n in ("api", "dask-scheduler", "dask-worker")}
    assert len(images) == 1  # the Dask client and cluster must run the same versions
    extras_arg = svc["api"]["build"]["args"]["EXTRAS"]
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    wanted = [r for name in extras_arg.strip("[]").split(",") for r in extras[name]]
    assert any(r.startswith("dask[distributed]") for r in wanted)
    assert any(r.startswith("psycopg") for r in wanted)
    dockerfile = (ROOT / "docker/Dockerfile").read_text()
    assert (
        'ARG EXTRAS=""' in dockerfile and 'pip install --no-deps ".${EXTRAS}"' in dockerfile
    )  # plain image: no extra
    # the compose image installs the lock of exactly its extras
    lock = svc["api"]["build"]["args"]["LOCK"]
    assert lock == "docker/requirements-cluster.lock"
    assert (
        f"--extra {' --extra '.join(extras_arg.strip('[]').split(','))} "
        in (ROOT / lock).read_text().splitlines()[1]
    )


# --- the image installs hash-pinned locks ----------------------------------------------------

# The image is python:3.11-slim on linux/amd64: the environment the locks' markers are read in.
_IMAGE_ENV = {
    "python_version": "3.11",
    "python_full_version": "3.11.0",
    "sys_platform": "linux",
    "platform_system": "Linux",
    "os_name": "posix",
    "platform_machine": "x86_64",
    "implementation_name": "cpython",
    "platform_python_implementation": "CPython",
}


def _read_lock(path) -> dict[str, tuple[str, int]]:
    """{canonical name: (version, number of hashes)} of a `uv pip compile --generate-hashes` file."""
    import re

    from packaging.utils import canonicalize_name

    pins: dict[str, tuple[str, int]] = {}
    name = None
    for line in path.read_text().splitlines():
        m = re.match(r"^([A-Za-z0-9_.\-]+)(\[[^\]]*\])?==([^ ;\\]+)", line)
        if m:
            name = canonicalize_name(m.group(1))
            pins[name] = (m.group(3), 0)
        elif name and line.strip().startswith("--hash=sha256:"):
            version, n = pins[name]
            pins[name] = (version, n + 1)
    return pins


def _closure_problems(roots, pins) -> list[str]:
    """Every requirement reachable from `roots` (pyproject strings) that the lock misses or pins
    outside its range. The dependencies of locked packages are read from the installed
    distributions' metadata (the shared venv installs the same pins)."""
    from importlib import metadata

    from packaging.requirements import Requirement
    from packaging.utils import canonicalize_name

    problems: list[str] = []
    seen: set[tuple[str, frozenset[str]]] = set()
    todo = [Requirement(r) for r in roots]
    while todo:
        req = todo.pop()
        name = canonicalize_name(req.name)
        if name == "phev-planner":
            continue
        if name not in pins:
            problems.append(f"{req} is not in the lock")
            continue
        version, n_hashes = pins[name]
        if not req.specifier.contains(version, prereleases=True):
            problems.append(f"{name}=={version} is outside {req}")
        if n_hashes == 0:
            problems.append(f"{name}=={version} has no hash")
        key = (name, frozenset(req.extras))
        if key in seen:
            continue
        seen.add(key)
        try:
            requires = metadata.requires(req.name) or []
        except metadata.PackageNotFoundError:
            continue  # not installed here: its own pins were still checked above
        for text in requires:
            sub = Requirement(text)
            extras = req.extras or {""}
            if sub.marker is None or any(
                sub.marker.evaluate({**_IMAGE_ENV, "extra": e}) for e in extras
            ):
                todo.append(sub)
    return problems


def _pyproject_requirements(extras: list[str]) -> list[str]:
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return list(project["dependencies"]) + [
        r for e in extras for r in project["optional-dependencies"][e]
    ]


def test_dockerfile_installs_from_the_hash_pinned_lock_then_the_project_without_deps():
    text = (ROOT / "docker/Dockerfile").read_text()
    lines = [line.strip() for line in text.splitlines()]
    assert "ARG LOCK=docker/requirements.lock" in lines
    assert "COPY ${LOCK} /tmp/requirements.lock" in lines
    locked = lines.index("RUN pip install --require-hashes -r /tmp/requirements.lock")
    project = next(
        i for i, line in enumerate(lines) if 'pip install --no-deps ".${EXTRAS}"' in line
    )
    assert locked < project  # the pinned dependencies first, the project itself resolves nothing
    # no other pip install could pull an unpinned version
    installs = [line for line in lines if "pip install" in line]
    assert len(installs) == 2, installs


def test_service_lock_covers_every_runtime_dependency():
    pins = _read_lock(ROOT / "docker/requirements.lock")
    assert _closure_problems(_pyproject_requirements([]), pins) == []
    # the service lock is the small one: none of the sweep or postgres extras' packages
    assert not {"dask", "distributed", "pyarrow", "psycopg"} & set(pins)


def test_cluster_lock_covers_the_compose_extras():
    extras = _compose()["services"]["api"]["build"]["args"]["EXTRAS"].strip("[]").split(",")
    pins = _read_lock(ROOT / "docker/requirements-cluster.lock")
    assert _closure_problems(_pyproject_requirements(extras), pins) == []
    assert {"dask", "distributed", "pyarrow", "psycopg"} <= set(pins)


def test_closure_check_finds_a_missing_or_out_of_range_pin():
    pins = _read_lock(ROOT / "docker/requirements.lock")
    del pins["scipy"]
    pins["numpy"] = ("1.0", 2)
    problems = _closure_problems(["scipy>=1.11", "numpy>=1.26"], pins)
    assert "scipy>=1.11 is not in the lock" in problems
    assert "numpy==1.0 is outside numpy>=1.26" in problems


def _nginx_size_bytes(v: str) -> int:
    units = {"k": 1024, "m": 1024**2, "g": 1024**3}
    return int(v[:-1]) * units[v[-1].lower()] if v[-1].lower() in units else int(v)


def _nginx_seconds(v: str) -> float:
    return float(v[:-1]) * {"s": 1, "m": 60}[v[-1]] if v[-1] in "sm" else float(v)


def test_proxy_limits_match_the_app():
    import re

    from app.settings import Settings

    svc = _compose()["services"]
    assert "./nginx.conf:/etc/nginx/nginx.conf:ro" in svc["proxy"]["volumes"]
    conf = (ROOT / "docker/nginx.conf").read_text()
    directives = dict(re.findall(r"^\s*([a-z_]+)\s+([^;{]+);", conf, flags=re.M))
    s = Settings()
    body = _nginx_size_bytes(directives["client_max_body_size"])
    # larger than the app's limit (so clients get its 413 problem), not unbounded
    assert s.max_body_bytes <= body <= 2 * s.max_body_bytes
    # a synchronous plan waits up to request_timeout_s before it becomes a job: the proxy waits longer
    assert _nginx_seconds(directives["proxy_read_timeout"]) > s.request_timeout_s
    for slow in (
        "client_header_timeout",
        "client_body_timeout",
        "send_timeout",
        "keepalive_timeout",
    ):
        assert _nginx_seconds(directives[slow]) <= 60, slow
    assert re.search(r"server api:8000 resolve;", conf)
    assert "location = /metrics { return 404; }" in conf
    for code in ("413", "429", "503"):
        assert re.search(rf"return {code} '\{{\"type\":\"urn:phev-planner:problem:", conf), code
    assert conf.count("default_type application/problem+json;") == 3
