# One image for every zgrasp service (docker-compose.yml picks the command per service).
FROM python:3.11-slim-bookworm
ENV DEBIAN_FRONTEND=noninteractive PYTHONUNBUFFERED=1
WORKDIR /opt/zgrasp
COPY scripts/setup-system.sh scripts/setup-system.sh
RUN apt-get update -qq && apt-get install -y -qq --no-install-recommends make && bash scripts/setup-system.sh
COPY . .
RUN pip install --no-cache-dir -e . && rerun analytics disable || true
CMD ["grasp", "--help"]
