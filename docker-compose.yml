# docker compose up --build --abort-on-container-exit --exit-code-from gcs
# flies the square once; the run folder lands in ./runs on the host.
# Without an image registry: ../shared/tools/local-docker, then
#   BASE_IMAGE=sitl-base:bookworm docker-compose up --build --abort-on-container-exit --exit-code-from gcs
# CONTROLLER (default mpc) is any name of flightkit/controllers.py (pid, mpc, ...); SEED and SITL_SPEED too.
#
# docker compose --profile campaign up --build --abort-on-container-exit --exit-code-from campaign campaign
# flies a campaign (CAMPAIGN_SPEC, bench/campaigns/nominal.toml) on a Dask scheduler and two workers, all
# on the host's loopback; results.parquet and the run folders land in ./campaigns/<spec name> on the host.
x-image: &image
  build:
    context: .
    network: host  # the build's pip reaches the package index through the host's network
    args:
      BASE_IMAGE: ${BASE_IMAGE:-python:3.12-slim}
  image: quad-mpc-sitl:latest
  network_mode: host

services:
  sitl:
    <<: *image
    command: ["sitl", "--listen", "127.0.0.1:4560", "--speed", "${SITL_SPEED:-0}", "--seed", "${SEED:-0}"]
  autopilot:
    <<: *image
    depends_on: [sitl]
    command: ["autopilot", "--sim", "127.0.0.1:4560", "--controller", "${CONTROLLER:-mpc}",
              "--gcs", "udpout:127.0.0.1:14550", "--api", "udpout:127.0.0.1:14540",
              "--state-dir", "/tmp/autopilot-state"]
  gcs:
    <<: *image
    depends_on: [autopilot]
    volumes:
      - ./runs:/app/runs
    command: ["sh", "-c", "gcs fly-square --connect udpin:127.0.0.1:14550 --side 10 --alt 5 --speed 2 --controller ${CONTROLLER:-mpc} --seed ${SEED:-0} --timeout 600 --out /app/runs/compose-$$(date +%Y%m%d-%H%M%S)"]

  # the campaign profile: a Dask scheduler, two single-threaded workers, and `campaign run` against them
  dask-scheduler:
    <<: *image
    profiles: [campaign]
    command: ["dask", "scheduler", "--host", "127.0.0.1", "--port", "8786", "--dashboard-address", "127.0.0.1:8787"]
  dask-worker-1: &worker
    <<: *image
    profiles: [campaign]
    depends_on: [dask-scheduler]
    volumes:
      - ./campaigns:/app/campaigns  # the run folders: the same path in every container
    command: ["dask", "worker", "tcp://127.0.0.1:8786", "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard"]
  dask-worker-2: *worker
  campaign:
    <<: *image
    profiles: [campaign]
    depends_on: [dask-worker-1, dask-worker-2]
    volumes:
      - ./campaigns:/app/campaigns
    command: ["sh", "-c", "spec=$${CAMPAIGN_SPEC:-bench/campaigns/nominal.toml}; campaign run $$spec --out /app/campaigns/$$(basename $$spec .toml) --scheduler tcp://127.0.0.1:8786 && campaign report /app/campaigns/$$(basename $$spec .toml)"]
