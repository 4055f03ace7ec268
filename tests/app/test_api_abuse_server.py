"""The API against a live server tried as an attacker would (issue #10), split from
tests/app/test_api_abuse.py so that the parallel run puts these real-socket cases on their own
worker: admission holds under 120 truly concurrent clients, chunked bodies over the limit are
413, long GET URLs answer problem+json, slow clients are cut off on deadlines, half-open
connections are closed. Each is bounded in time by the server's own deadlines (1-2 s here).
"""

from __future__ import annotations

import asyncio
import json
import socket
import time

import httpx
import pytest

from tests.app.conftest import SHORT_PLAN, LiveServer
from tests.app.test_api_abuse import PROBLEM, URN


def raw_request(
    port: int, head: bytes, chunks=(), pause_s: float = 0.0, read_timeout_s: float = 10.0
) -> bytes:
    """Send ``head`` then each chunk (``pause_s`` apart) on a real socket; what the server sent back."""
    import select

    with socket.create_connection(("127.0.0.1", port), timeout=read_timeout_s) as s:
        s.sendall(head)
        try:
            for c in chunks:
                if pause_s:
                    time.sleep(pause_s)
                if select.select([s], [], [], 0)[0]:
                    break  # the server has answered: stop sending, read it
                s.sendall(c)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the server answered and closed while we were still sending
        out = b""
        try:
            while True:
                data = s.recv(65536)
                if not data:
                    break
                out += data
        except (ConnectionResetError, TimeoutError):
            pass
        return out


def parse_response(raw: bytes) -> tuple[int, dict[str, str], bytes]:
    head, _, body = raw.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split()[1])
    headers = {
        k.strip().lower(): v.strip() for k, v in (ln.split(":", 1) for ln in lines[1:] if ":" in ln)
    }
    if "content-length" in headers:
        body = body[: int(headers["content-length"])]  # the first response only
    return status, headers, body


def chunked(total: int, size: int = 10_000):
    piece = b'{"pad": "' + b"x" * size
    sent = 0
    while sent < total:
        yield b"%x\r\n%s\r\n" % (len(piece), piece)
        sent += len(piece)
    yield b"0\r\n\r\n"


@pytest.fixture(scope="module")
def guarded_server(tmp_path_factory):
    """A live server with a small pending limit and short deadlines for slow clients."""
    server = LiveServer(
        tmp_path_factory.mktemp("abuse") / "plans.sqlite",
        PHEV_MAX_PENDING="8",
        PHEV_HEADER_TIMEOUT_S="1",
        PHEV_BODY_TIMEOUT_S="2",
        PHEV_MAX_BODY_BYTES="100000",
        PHEV_MAX_HEADER_BYTES="16384",
    ).start()
    yield server
    server.stop()


@pytest.mark.slow
def test_admission_is_atomic_under_120_concurrent_clients(guarded_server):
    # each job is a DP of ~450 steps x 20,000 SOC points: ~0.1-1 s on the one worker, far
    # longer than it takes the burst to arrive, so the burst meets a full pool
    job = SHORT_PLAN | {"strategies": ["dp"], "soc_points": 20000}
    n = 120

    async def burst() -> list[httpx.Response]:
        limits = httpx.Limits(max_connections=n, max_keepalive_connections=0)
        async with httpx.AsyncClient(base_url=guarded_server.url, timeout=60, limits=limits) as c:
            gate = asyncio.Event()

            async def one() -> httpx.Response:
                await gate.wait()
                return await c.post("/v1/plans", json=job, headers={"Prefer": "respond-async"})

            tasks = [asyncio.create_task(one()) for _ in range(n)]
            await asyncio.sleep(0.05)
            gate.set()  # all at once
            return await asyncio.gather(*tasks)

    responses = asyncio.run(burst())
    codes = [r.status_code for r in responses]
    assert set(codes) <= {202, 503}, codes
    for r in responses:
        if r.status_code == 503:
            assert r.headers["retry-after"].isdigit() and r.json()["type"] == URN + "overloaded"
    assert codes.count(503) > 0 and codes.count(202) >= 8
    detail = httpx.get(guarded_server.url + "/readyz", timeout=10).json()["detail"]
    assert detail["max_pending"] == 8
    assert detail["admitted_peak"] == 8  # reached, never exceeded


@pytest.mark.slow
@pytest.mark.parametrize("path", ["/v1/plans", "/v1/elevation", "/v1/simulations"])
def test_chunked_body_over_the_limit_is_413(guarded_server, path):
    head = (
        f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        "Transfer-Encoding: chunked\r\n\r\n"
    ).encode()
    status, headers, body = parse_response(
        raw_request(guarded_server.port, head, chunked(300_000), pause_s=0.005)
    )
    assert status == 413 and headers["content-type"] == PROBLEM
    assert json.loads(body)["type"] == URN + "body-too-large"


@pytest.mark.slow
def test_a_url_over_the_head_limit_is_a_problem_not_plain_text(guarded_server):
    # this server takes 16 KB of head. A complete head over it reaches the app (414): 800
    # points, a 21 KB URL sent in one write (one loopback segment, so one read). 5,000 points
    # (the old GET limit) is a 160 KB URL; sent slowly, h11's incomplete-head limit answers
    # (400). (Sent in one write, 160 KB may still arrive in several reads, and then it is the
    # 400 too: which one is up to the kernel, so each case sends what decides it.)
    def head_of(n: int) -> bytes:
        pts = "&".join(f"points=45.{i:04d},-122.6793" for i in range(n))
        return f"GET /v1/elevation?{pts} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n".encode()

    short, head = head_of(800), head_of(5000)
    assert 16384 < len(short) < 32768
    for first, chunks, status_, slug in (
        (short, [], 414, "uri-too-long"),
        (
            head[:4096],
            [head[i : i + 4096] for i in range(4096, len(head), 4096)],
            400,
            "malformed-request",
        ),
    ):
        raw = raw_request(guarded_server.port, first, chunks, pause_s=0.01 if chunks else 0)
        status, headers, body = parse_response(raw)
        assert status == status_ and headers["content-type"] == PROBLEM
        p = json.loads(body)
        assert (
            p["type"] == URN + slug
            and "PHEV_MAX_HEADER_BYTES" in p["detail"]
            and "POST" in p["detail"]
        )


@pytest.mark.slow
def test_headers_one_byte_at_a_time_are_cut_off(guarded_server):
    head = b"POST /v1/plans HTTP/1.1\r\nHost: 127.0.0.1\r\n"
    t0 = time.monotonic()
    raw = raw_request(guarded_server.port, head, [b"X"] * 40, pause_s=0.25)  # 10 s if never cut off
    status, headers, body = parse_response(raw)
    assert status == 408 and json.loads(body)["type"] == URN + "request-timeout"
    assert time.monotonic() - t0 < 9  # cut off at the 1 s deadline, not after the client's 10 s


@pytest.mark.slow
def test_a_slow_body_is_cut_off(guarded_server):
    body = json.dumps(SHORT_PLAN).encode()
    head = (
        f"POST /v1/plans HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        f"Content-Length: {len(body)}\r\n\r\n"
    ).encode()
    t0 = time.monotonic()
    raw = raw_request(guarded_server.port, head, [bytes([b]) for b in body[:40]], pause_s=0.25)
    status, headers, payload = parse_response(raw)
    assert status == 408 and json.loads(payload)["type"] == URN + "body-timeout"
    assert time.monotonic() - t0 < 9


@pytest.mark.slow
def test_half_open_connections_are_closed_and_the_server_still_answers(guarded_server):
    socks = [
        socket.create_connection(("127.0.0.1", guarded_server.port), timeout=10) for _ in range(200)
    ]
    try:
        for s in socks[:100]:
            s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")  # half a request head
        time.sleep(0.2)
        assert httpx.get(guarded_server.url + "/healthz", timeout=10).status_code == 200
        closed = 0
        deadline = time.monotonic() + 8
        for s in socks:
            s.settimeout(max(0.1, deadline - time.monotonic()))
            try:
                while s.recv(4096):
                    pass
                closed += 1  # EOF: the server closed it
            except (TimeoutError, ConnectionResetError):
                pass
        assert closed == len(socks)
    finally:
        for s in socks:
            s.close()
    assert httpx.get(guarded_server.url + "/healthz", timeout=10).status_code == 200
