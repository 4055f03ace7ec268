# phev-planner HTTP API. Build from the repository root:
#   docker build -f docker/Dockerfile -t phev-planner .
#   docker run -p 8000:8000 -v phev-store:/data phev-planner
# (Docker cannot run on the development machines; this file is linted, not built, there.)
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PHEV_HOST=0.0.0.0 \
    PHEV_PORT=8000 \
    PHEV_DATA_DIR=/data \
    NUMBA_CACHE_DIR=/tmp/numba-cache

# Built alone, the image installs no extra: one API container with the SQLite store in /data.
# compose.yaml builds it with EXTRAS="[sweep,postgres]" (Dask, psycopg) and the matching
# LOCK=docker/requirements-cluster.lock as the one image of the API replicas, the Dask scheduler
# and the Dask workers (docs/DEPLOY.md).
# The dependencies come from a hash-pinned lock (pyproject.toml keeps the ranges); the project
# itself is installed after it with --no-deps, so pip never resolves a version of its own.
# docs/DEPLOY.md ("Locked dependencies") says how to regenerate the locks.
ARG EXTRAS=""
ARG LOCK=docker/requirements.lock
WORKDIR /app
COPY ${LOCK} /tmp/requirements.lock
RUN pip install --require-hashes -r /tmp/requirements.lock
# The bundled data (road graphs, DEMs, cycles, vehicles) is package data of gis/ and simcore/.
COPY pyproject.toml README.md ./
COPY app ./app
COPY gis ./gis
COPY simcore ./simcore
COPY research ./research
COPY phev_errors ./phev_errors
COPY phev_numba ./phev_numba
RUN pip install --no-deps ".${EXTRAS}" \
 && pip check \
 && useradd --system --uid 10001 --home-dir /data --create-home phev \
 && mkdir -p /tmp/numba-cache && chown phev /tmp/numba-cache

USER phev
VOLUME ["/data"]
EXPOSE 8000
# /healthz answers as soon as the server listens; /readyz once data is loaded and workers are warm.
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
  CMD python -c "import urllib.request,sys; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=4).status == 200 else 1)"
CMD ["phev-planner", "serve", "--host", "0.0.0.0", "--port", "8000"]
