# One image for the services (sitl, autopilot, gcs; the campaign's Dask scheduler and workers); see
# docker-compose.yml.
ARG BASE_IMAGE=python:3.12-slim
FROM ${BASE_IMAGE}
ENV PYTHONUNBUFFERED=1 VIRTUAL_ENV=/opt/venv PATH=/opt/venv/bin:$PATH
RUN python3 -m venv /opt/venv && /opt/venv/bin/pip install --quiet --upgrade pip
WORKDIR /app
COPY pyproject.toml README.md ./
COPY flightkit ./flightkit
COPY sitl ./sitl
COPY autopilot ./autopilot
COPY gcs ./gcs
COPY launcher ./launcher
COPY campaign ./campaign
COPY bench/campaigns ./bench/campaigns
RUN pip install --quiet --no-cache-dir .
