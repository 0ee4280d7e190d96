# syntax=docker/dockerfile:1
# tla-edge services in one image: the service is chosen by the command, e.g.
#   docker run --rm tla-edge activemap --map /usr/share/tla/scenarios/paper-corridor-4tl.json ...
#   docker run --rm tla-edge advisory --shard 0/2 ...    docker run --rm -p 8000:8000 tla-edge hmi ...
# Build from the repository root:  docker build -t tla-edge .
# Deployment (compose, Kubernetes, credentials): docs/deploy.md.

ARG PYTHON=3.11

FROM python:${PYTHON}-slim AS build
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /src
COPY pyproject.toml README.md ./
COPY services ./services
COPY simulator ./simulator
COPY hmi ./hmi
COPY scenarios ./scenarios
RUN python -m venv /opt/tla \
 && /opt/tla/bin/pip install --upgrade pip \
 && /opt/tla/bin/pip install /src \
 && /opt/tla/bin/tla --help > /dev/null

FROM python:${PYTHON}-slim
LABEL org.opencontainers.image.title="tla-edge" \
      org.opencontainers.image.description="Connected traffic-light guidance at the edge: active map, MTLA/NMPC advisory, HMI, simulator" \
      org.opencontainers.image.licenses="Apache-2.0"
RUN groupadd --system --gid 10001 tla \
 && useradd --system --uid 10001 --gid tla --home-dir /var/lib/tla --create-home --shell /usr/sbin/nologin tla
COPY --from=build /opt/tla /opt/tla
COPY scenarios/*.json /usr/share/tla/scenarios/
ENV PATH=/opt/tla/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    XDG_DATA_HOME=/var/lib/tla \
    MPLCONFIGDIR=/tmp/matplotlib
USER 10001:10001
WORKDIR /var/lib/tla
VOLUME ["/var/lib/tla"]
EXPOSE 8000
# Healthy iff the service's liveliness token is visible on the key space (tla health): set
# TLA_HEALTH_SERVICE (and TLA_HEALTH_INSTANCE) with the Zenoh settings the service uses.
HEALTHCHECK --interval=15s --timeout=10s --start-period=30s --retries=3 CMD ["tla", "health"]
ENTRYPOINT ["tla"]
CMD ["--help"]
