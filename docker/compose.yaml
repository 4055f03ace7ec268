# docker compose -f docker/compose.yaml up --build
# The API with a named volume for the plan store (/data/plans.sqlite: back it up by copying).
services:
  api:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: phev-planner:latest
    ports:
      - "127.0.0.1:8000:8000"
    environment:
      PHEV_WORKERS: "2"
      PHEV_STORE_PATH: /data/plans.sqlite
      # PHEV_DP_MAX_CELLS: "400000000"   # see docs/API.md for every setting
    volumes:
      - plan-store:/data
    restart: unless-stopped

  # --- Dask (issue 7): a scheduler and workers for `phev-planner sweep` / `reproduce` -------
  # Started only with the "dask" profile:
  #   docker compose -f docker/compose.yaml --profile dask up -d --scale dask-worker=4
  #   phev-planner sweep --scheduler tcp://127.0.0.1:8786 --kp 0.5,1,2,4 --cycle udds,hwfet --out /tmp/sweep
  # Scheduler and workers share one image: the API's Dockerfile built with the "sweep" extra
  # (Dask, pyarrow), so they run the same code as the client; the API image stays without it.
  # Ports are published on the host's loopback only; the dashboard stays off.
  dask-scheduler:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      args:
        EXTRAS: "[sweep]"
    image: phev-planner-sweep:latest
    profiles: ["dask"]
    command: ["dask", "scheduler", "--host", "0.0.0.0", "--port", "8786", "--no-dashboard"]
    ports:
      - "127.0.0.1:8786:8786"
    healthcheck:
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('127.0.0.1', 8786), 2)"]
      interval: 10s
      timeout: 3s
      retries: 5

  dask-worker:
    image: phev-planner-sweep:latest
    profiles: ["dask"]
    depends_on:
      dask-scheduler:
        condition: service_healthy
    # one single-threaded worker process per container (the kernels are numba, one core each)
    command: ["dask", "worker", "tcp://dask-scheduler:8786", "--nworkers", "1", "--nthreads", "1",
              "--memory-limit", "4GiB", "--no-dashboard"]
    environment:
      NUMBA_CACHE_DIR: /tmp/numba-cache
    deploy:
      replicas: 2

volumes:
  plan-store:
