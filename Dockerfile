# One image for every zgrasp service (docker-compose.yml picks the command per service).
FROM python:3.11-slim-bookworm
ENV DEBIAN_FRONTEND=noninteractive PYTHONUNBUFFERED=1
# one OpenBLAS thread per service (zgrasp/cli.py PROCESS_ENV_DEFAULTS: a second one only spins)
ENV OPENBLAS_NUM_THREADS=1
# The router's port: `docker build --build-arg ZGRASP_ROUTER_PORT=7500 .` (or `-e ZGRASP_ROUTER=...` at run
# time); docker-compose.yml passes every service its router explicitly.
ARG ZGRASP_ROUTER_PORT=7447
ENV ZGRASP_ROUTER=tcp/127.0.0.1:${ZGRASP_ROUTER_PORT}
WORKDIR /opt/zgrasp
COPY scripts/setup-system.sh scripts/setup-system.sh
RUN apt-get update -qq && apt-get install -y -qq --no-install-recommends make && bash scripts/setup-system.sh
COPY . .
# A failed install fails the build. The wheel carries the default config (zgrasp/config).
# EXTRAS: the real-cell drivers, e.g. "realsense,ur" (docker-compose.yml's real-cell profile passes it)
ARG EXTRAS=""
RUN pip install --no-cache-dir ".${EXTRAS:+[$EXTRAS]}" && rerun analytics disable
EXPOSE ${ZGRASP_ROUTER_PORT}
CMD ["grasp", "--help"]
