"""Service settings, read from the environment (prefix ``PHEV_``); the table is in docs/API.md.

Every limit that keeps one request from exhausting the machine lives here, with its default.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from app.paths import default_data_dir

__all__ = ["PAGE_CSP", "Settings", "default_data_dir", "get_settings"]


#: Content-Security-Policy of the HTML pages: scripts, styles, images, fonts and fetches from the
#: app itself only ('self': the vendored map library and static files); images also as data:
#: URIs; inline *styles* allowed (matplotlib's inline SVG charts carry style attributes; no
#: script can run from them) but no inline script; no framing, no <base>, forms post to 'self'.
PAGE_CSP = (
    "default-src 'none'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; "
    "font-src 'self'; connect-src 'self'; manifest-src 'self'; base-uri 'none'; form-action 'self'; "
    "frame-ancestors 'none'"
)


class Settings(BaseSettings):
    """Settings of the HTTP service (environment variables ``PHEV_<NAME>``)."""

    model_config = SettingsConfigDict(env_prefix="PHEV_", extra="ignore", frozen=True)

    host: str = Field(default="127.0.0.1", description="address `phev-planner serve` binds")
    port: int = Field(default=8000, ge=0, le=65535, description="port `phev-planner serve` binds")
    data_dir: Path = Field(
        default_factory=default_data_dir, description="folder for the plan store"
    )
    store_path: Path | None = Field(
        default=None, description="SQLite file of plans and jobs (default <data_dir>/plans.sqlite)"
    )
    max_stored_vehicles: int = Field(
        default=1000,
        ge=0,
        description="most vehicles POST /v1/vehicles may store per API key (without keys: in all)",
    )
    regions_dir: Path | None = Field(
        default=None,
        description="folder of user regions (`phev-planner regions add`; default <data_dir>/regions)",
    )
    max_body_bytes: int = Field(default=2_000_000, gt=0, description="largest request body [bytes]")
    max_profile_points: int = Field(
        default=50_000,
        ge=2,
        description="most samples of a speed profile (uploaded or predicted, after round trips)",
    )
    max_polyline_points: int = Field(
        default=5_000,
        ge=2,
        description="most vertices of a POST /v1/elevation polyline or GET points",
    )
    dp_max_cells: int = Field(
        default=400_000_000,
        gt=0,
        description="DP memory budget: soc_points x time steps (1 byte of policy per cell)",
    )
    job_threshold_cells: int = Field(
        default=20_000_000,
        ge=0,
        description="a plan whose DP grid exceeds this (soc_points x steps) runs as a job (202)",
    )
    request_timeout_s: float = Field(
        default=20.0,
        gt=0,
        description="longest a request waits for CPU work; a plan still running then becomes a job (202), a simulation fails with 503",
    )
    max_pending: int = Field(
        default=32,
        ge=1,
        description="most plans/simulations queued or running at once; more get 503 with Retry-After",
    )
    workers: int = Field(default=2, ge=1, description="worker processes (or threads) for CPU work")
    executor: Literal["process", "thread", "dask"] = Field(
        default="process",
        description="process pool (default: a DP never stalls the event loop), threads (tests, debugging) or a Dask cluster (`dask_scheduler`)",
    )
    dask_scheduler: str | None = Field(
        default=None,
        max_length=500,
        pattern=r"^(tcp|tls|inproc)://\S+$",
        description="address of the Dask scheduler plan jobs run on when executor is `dask` (tcp://host:8786)",
    )
    database_url: str | None = Field(
        default=None,
        max_length=2000,
        pattern=r"^postgres(ql)?(\+psycopg)?://\S+$",
        description="PostgreSQL database of plans and jobs (postgresql://user:password@host:5432/db), shared by API replicas; unset: the SQLite file store_path",
    )
    database_pool_size: int = Field(
        default=5,
        ge=1,
        le=100,
        description="PostgreSQL connections each process keeps (as many again may open in bursts)",
    )
    job_lease_s: float = Field(
        default=30.0,
        gt=0,
        le=3600,
        description="how long a job's claim holds without its server's heartbeat (renewed every third of it); after that another server retries or interrupts the job",
    )
    job_max_attempts: int = Field(
        default=2,
        ge=1,
        le=10,
        description="attempts of a job whose server died (lease expired) before it fails as interrupted; a job whose worker crashed is not retried",
    )
    plan_retention_days: float = Field(
        default=30.0,
        ge=0,
        description="delete plans (and finished jobs) older than this [days], checked at start-up and hourly; their ids then answer 410; 0: keep plans however old",
    )
    store_max_mb: float = Field(
        default=2048.0,
        ge=0,
        description="most megabytes (10^6 bytes) of stored plans; over it the oldest plans are deleted (down to 90 % of it) and their ids answer 410; 0: no limit",
    )
    max_plans_per_key: int = Field(
        default=2000,
        ge=0,
        description="most plans one API key may have stored (only with api_keys); more answer 507 `plan-quota-full`; 0: no limit",
    )
    max_evaluations_per_key: int = Field(
        default=2,
        ge=0,
        description="most evaluations (POST /v1/evaluations) one API key may have queued or running at once (everyone's together without api_keys); more answer 429 `evaluation-limit`; 0: no limit",
    )
    test_hold_file: Path | None = Field(
        default=None,
        description="tests only: while this file exists, plan workers pause after each progress report (lets a test hold a job running); never set in production",
    )
    warmup: bool = Field(
        default=True, description="warm the numba kernels and region indexes at start-up"
    )
    # slow clients and connections (docs/API.md, "Slow clients and connections")
    header_timeout_s: float = Field(
        default=10.0,
        gt=0,
        le=600,
        description="a request line and headers must arrive within this [s], else 408 and the connection closes",
    )
    body_timeout_s: float = Field(
        default=30.0,
        gt=0,
        le=3600,
        description="a request body must arrive within this [s] of the request head, else 408",
    )
    keep_alive_timeout_s: int = Field(
        default=5,
        ge=1,
        le=600,
        description="an idle keep-alive connection closes after this [s] (uvicorn timeout_keep_alive)",
    )
    limit_concurrency: int = Field(
        default=256,
        ge=8,
        description="most requests in progress at once (the probes /healthz and /readyz not counted); beyond it 503 `overloaded` with Retry-After",
    )
    max_connections: int = Field(
        default=2000,
        ge=16,
        description="most open connections; at the limit a new one closes the connection idle the longest (none idle: 503 `overloaded`)",
    )
    max_connections_per_client: int = Field(
        default=32,
        ge=0,
        description="most connections one client address holds (0: no limit; trusted proxies of forwarded_allow_ips are not limited); beyond it 503 `too-many-connections` with Retry-After, probes still answered",
    )
    max_header_bytes: int = Field(
        default=65536,
        ge=4096,
        le=1_048_576,
        description="largest request line plus headers [bytes] (h11 incomplete-event size); beyond it 400",
    )
    backlog: int = Field(default=256, ge=16, description="listen backlog of the socket")
    forwarded_allow_ips: str = Field(
        default="127.0.0.1",
        description="proxies whose X-Forwarded-For/-Proto are trusted (comma-separated; empty: none)",
    )
    # browsers and access control (docs/API.md, "Security")
    cors_origins: Annotated[list[str], NoDecode] = Field(
        default_factory=list,
        description="origins allowed to call the API from a browser (CORS); empty: CORS off",
    )
    api_keys: Annotated[list[str], NoDecode] = Field(
        default_factory=list,
        description="API keys as ID:SHA256HEX of the key (`phev-planner serve --new-api-key ID` prints one); empty: no keys needed",
    )
    rate_limit_per_min: int = Field(
        default=120,
        ge=1,
        description="requests per minute per API key (sustained; only with api_keys)",
    )
    rate_limit_burst: int = Field(
        default=30,
        ge=1,
        description="requests an API key may send at once before the per-minute rate applies",
    )
    content_security_policy: str = Field(
        default=PAGE_CSP,
        description="Content-Security-Policy of HTML pages (the app's own pages load only its own scripts, styles and images)",
    )

    # small revisions and their retention (issue #29; docs/DEPLOY.md "Revisions")
    revision_keep_last: int = Field(
        default=10,
        ge=1,
        le=100_000,
        description="revisions of a plan always kept (the newest; the last one is what the next progress report is checked against)",
    )
    revision_retention_hours: float = Field(
        default=24.0,
        ge=0,
        le=24 * 3650,
        description="every revision is kept this long [hours]; older ones beyond the newest PHEV_REVISION_KEEP_LAST of their plan are deleted (checked hourly and as a plan gets new revisions); 0: only the newest N",
    )
    replan_cache_plans: int = Field(
        default=256,
        ge=1,
        le=100_000,
        description="re-planning contexts (a plan's route, road, predicted and eco velocity) each worker keeps in memory, least recently used dropped first (~1-3 MB each)",
    )

    @field_validator("cors_origins", "api_keys", mode="before")
    @classmethod
    def _comma_list(cls, v: Any) -> Any:
        """``PHEV_API_KEYS=a:HEX,b:HEX`` or a JSON list."""
        if isinstance(v, str):
            v = v.strip()
            if v.startswith("["):
                import json

                return json.loads(v)
            return [x.strip() for x in v.split(",") if x.strip()]
        return v

    @field_validator("api_keys")
    @classmethod
    def _key_format(cls, v: list[str]) -> list[str]:
        import re

        for entry in v:
            if not re.fullmatch(r"[A-Za-z0-9_.-]{1,64}:[0-9a-f]{64}", entry):
                raise ValueError(
                    "each API key entry is ID:SHA256HEX (the SHA-256 of the key in lowercase hex), "
                    "as `phev-planner serve --new-api-key ID` prints it; never the key itself"
                )
        ids = [e.split(":", 1)[0] for e in v]
        if len(set(ids)) != len(ids):
            raise ValueError("API key ids must be unique")
        return v

    @model_validator(mode="after")
    def _store(self) -> Settings:
        if self.store_path is None:
            object.__setattr__(self, "store_path", self.data_dir / "plans.sqlite")
        if self.regions_dir is None:
            object.__setattr__(self, "regions_dir", self.data_dir / "regions")
        return self

    @property
    def store_target(self) -> str:
        """Where plans and jobs live: the PostgreSQL URL if set, else the SQLite file."""
        return self.database_url or str(self.store_file)

    @property
    def store_file(self) -> Path:
        assert self.store_path is not None
        return self.store_path

    @property
    def regions_folder(self) -> Path:
        assert self.regions_dir is not None
        return self.regions_dir


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    return Settings()


def settings_error(exc: Exception) -> str:
    """One line for a settings error (a pydantic ``ValidationError`` of :class:`Settings`):
    the environment variable and what is wrong with it, never the value (it may be a secret)."""
    errors = getattr(exc, "errors", None)
    if not callable(errors):
        return str(exc).splitlines()[0]
    parts = []
    for e in errors(include_input=False, include_url=False):
        name = "PHEV_" + str(e["loc"][0]).upper() if e.get("loc") else "settings"
        msg = str(e.get("msg", "invalid")).removeprefix("Value error, ")
        parts.append(f"{name}: {msg}")
    return "; ".join(parts) or "invalid settings"
