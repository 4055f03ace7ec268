"""``phev-planner serve``: the HTTP API (uvicorn) on the bundled regions."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import socket


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "serve",
        help="run the HTTP API (OpenAPI docs at /docs)",
        description="Serve the HTTP API with uvicorn. Settings come from PHEV_* environment "
        "variables (docs/API.md); --host/--port override PHEV_HOST/PHEV_PORT.",
    )
    p.add_argument("--host", default=None, help="address to bind (default PHEV_HOST or 127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="port (default PHEV_PORT or 8000)")
    p.add_argument(
        "--log-level",
        default="info",
        choices=["critical", "error", "warning", "info", "debug"],
        help="uvicorn's log level (default info)",
    )
    p.add_argument(
        "--new-api-key",
        metavar="ID",
        default=None,
        help="print a new random API key for ID and its PHEV_API_KEYS entry (the key's SHA-256), "
        "then exit; the server keeps only the entry",
    )
    p.set_defaults(func=run)


def new_api_key(key_id: str) -> int:
    import re
    import sys

    from app.security import key_hash, new_key

    if not re.fullmatch(r"[A-Za-z0-9_.-]{1,64}", key_id):
        print("error: an API key id is 1-64 letters, digits, '_', '.' or '-'", file=sys.stderr)
        return 2
    key = new_key()
    print(f"key (give it to the client; it is not stored): {key}")
    print(f"entry (add it to PHEV_API_KEYS, comma-separated): {key_id}:{key_hash(key)}")
    return 0


def run(args: argparse.Namespace) -> int:
    import sys

    if args.new_api_key is not None:
        return new_api_key(args.new_api_key)

    import uvicorn
    from pydantic import ValidationError

    from app.main import create_app
    from app.server import uvicorn_options
    from app.services.executors import ExecutorError
    from app.settings import Settings, settings_error
    from app.store import StoreError

    try:
        settings = Settings()
    except ValidationError as exc:  # e.g. a malformed PHEV_API_KEYS: one line, not a traceback
        print(f"error: {settings_error(exc)}", file=sys.stderr)
        return 2
    overrides = {k: v for k, v in (("host", args.host), ("port", args.port)) if v is not None}
    if overrides:
        settings = settings.model_copy(update=overrides)
    try:
        app = create_app(settings)
    except (StoreError, ExecutorError) as exc:  # one line an operator can act on, not a traceback
        print(f"error: {exc}", file=sys.stderr)
        return 1
    where = app.state.services.store.describe()
    url = f"http://{settings.host}:{settings.port}/"
    progress = WarmUpProgress()
    progress.start(
        "warming up before listening on "
        f"{url} (regions, vehicles, worker processes, numba kernels: the first start after "
        "an install compiles the kernels, minutes; later starts take seconds)"
    )

    class Server(uvicorn.Server):
        """uvicorn's server, saying so once its sockets listen (after the warm-up)."""

        async def startup(self, sockets: list[socket.socket] | None = None) -> None:
            warm = self.lifespan.startup  # the app's start-up (the warm-up), then the sockets

            async def warm_then_quiet() -> None:
                await warm()
                progress.stop()  # no warm-up line once the sockets listen

            self.lifespan.startup = warm_then_quiet
            await super().startup(sockets)
            if self.started and not self.should_exit:
                print(
                    f"phev-planner listening on {url} (plan page; API docs {url}docs; store "
                    f"{where}), ready after {progress.elapsed_s():.0f} s",
                    file=sys.stderr,
                    flush=True,
                )

    config = uvicorn.Config(app, log_level=args.log_level, **uvicorn_options(settings))
    try:
        Server(config).run()
    finally:
        progress.stop()
    return 0


class WarmUpProgress:
    """Warm-up progress on stderr: the start-up's log lines as they come (``phev_planner.*``
    at INFO: loading the catalogue, compiling the kernels, each worker warm) and, while it
    lasts, a line every :attr:`every_s` seconds saying how long it has taken so far."""

    every_s = 20.0

    def __init__(self) -> None:
        import threading
        import time

        self._t0 = time.monotonic()
        self._done = threading.Event()
        self._stage = "starting"
        self._handler: Any = None

    def elapsed_s(self) -> float:
        import time

        return time.monotonic() - self._t0

    def say(self, text: str) -> None:
        import sys

        print(f"[warm-up {self.elapsed_s():4.0f} s] {text}", file=sys.stderr, flush=True)

    def start(self, first: str) -> None:
        import logging
        import threading

        progress = self

        class Handler(logging.Handler):
            def emit(self, record: logging.LogRecord) -> None:
                if progress._done.is_set():
                    return
                progress._stage = record.getMessage()
                progress.say(progress._stage)

        self._handler = Handler(logging.INFO)
        logger = logging.getLogger("phev_planner")
        logger.addHandler(self._handler)
        if logger.getEffectiveLevel() > logging.INFO:
            logger.setLevel(logging.INFO)
        self.say(first)
        threading.Thread(target=self._tick, name="phev-warm-up-progress", daemon=True).start()

    def _tick(self) -> None:
        while not self._done.wait(self.every_s):
            self.say(f"still warming up: {self._stage}")

    def stop(self) -> None:
        import logging

        if self._done.is_set():
            return
        self._done.set()
        if self._handler is not None:
            logging.getLogger("phev_planner").removeHandler(self._handler)
