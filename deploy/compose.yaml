# tla-edge on one edge node: a zenohd router with access control, the active map, two advisory
# shards and the HMI; `--profile demo` adds the simulator (vehicles and signals of the paper road).
#
#   docker compose -f deploy/compose.yaml up -d                   # services
#   docker compose -f deploy/compose.yaml --profile demo up -d    # ... and the simulator
#   docker compose -f deploy/compose.yaml -f deploy/compose.tls.yaml up -d   # TLS (production)
#
# Every service is a Zenoh client of the router (TLA_MODE=client, TLA_CONNECT), multicast off,
# authenticated with its role's credentials: each container sees only its own client file,
# deploy/zenoh/client-<role>.json5, as /etc/tla/zenoh/client.json5 (TLA_ZENOH_CONFIG).
# The committed credentials are for development: for a real site render your own into a
# directory and point TLA_ZENOH_DIR at it (docs/deploy.md "Credentials and access control").
# Start-up order by health: router listening -> active map alive -> advisory, HMI -> simulator.

name: tla-edge

x-tla: &tla
  image: ${TLA_IMAGE:-tla-edge:latest}
  build:
    context: ..
    dockerfile: Dockerfile
  restart: unless-stopped
  read_only: true
  tmpfs:
    - /tmp
  depends_on: &after-router
    router:
      condition: service_healthy

x-env: &env
  TLA_ZENOH_CONFIG: /etc/tla/zenoh/client.json5
  TLA_MODE: client
  TLA_CONNECT: ${TLA_ROUTER_ENDPOINT:-tcp/router:7447}
  TLA_MULTICAST: "false"
  TLA_LOG_LEVEL: ${TLA_LOG_LEVEL:-INFO}

x-health: &health
  interval: 15s
  timeout: 10s
  retries: 3
  start_period: 60s

services:
  router:
    image: eclipse/zenoh:1.10.2
    restart: unless-stopped
    command: ["-c", "/etc/zenoh/router.json5"]
    environment:
      RUST_LOG: ${TLA_ROUTER_LOG:-info}
    ports:
      - "7447:7447/tcp"
    volumes:
      - ${TLA_ZENOH_DIR:-./zenoh}/${TLA_ROUTER_CONFIG:-router.json5}:/etc/zenoh/router.json5:ro
      - ${TLA_ZENOH_CREDENTIALS:-./zenoh/credentials.dev.txt}:/etc/zenoh/credentials.txt:ro
    healthcheck:
      # busybox in the image: healthy once the listener is up
      test: ["CMD-SHELL", "netstat -ltn | grep -q ':7447 '"]
      interval: 5s
      timeout: 3s
      retries: 12

  activemap:
    <<: *tla
    command:
      - activemap
      - --map
      - ${TLA_MAP:-/usr/share/tla/scenarios/paper-corridor-4tl.json}
      - --db
      - /var/lib/tla/activemap.db
      - --site
      - ${TLA_SITE:-demo}
      - --instance
      - activemap
    environment:
      <<: *env
    volumes:
      - ${TLA_ZENOH_DIR:-./zenoh}/client-activemap${TLA_CLIENT_SUFFIX:-.json5}:/etc/tla/zenoh/client.json5:ro
      - activemap-data:/var/lib/tla
    healthcheck:
      <<: *health
      test: ["CMD", "tla", "health", "--service", "activemap", "--instance", "activemap", "--site", "${TLA_SITE:-demo}"]

  # Two advisory shards: each serves the vehicles with crc32(id) mod 2 == k. To scale, add
  # advisory-2 ... and change every --shard k/N to the new N (docs/deploy.md "Scaling").
  advisory-0:
    <<: *tla
    command: [advisory, --site, "${TLA_SITE:-demo}", --shard, "0/2", --workers, "1", --instance, advisory-0]
    environment:
      <<: *env
    volumes:
      - ${TLA_ZENOH_DIR:-./zenoh}/client-advisory${TLA_CLIENT_SUFFIX:-.json5}:/etc/tla/zenoh/client.json5:ro
    depends_on:
      <<: *after-router
      activemap:
        condition: service_healthy
    healthcheck:
      <<: *health
      test: ["CMD", "tla", "health", "--service", "advisory", "--instance", "advisory-0", "--site", "${TLA_SITE:-demo}"]

  advisory-1:
    <<: *tla
    command: [advisory, --site, "${TLA_SITE:-demo}", --shard, "1/2", --workers, "1", --instance, advisory-1]
    environment:
      <<: *env
    volumes:
      - ${TLA_ZENOH_DIR:-./zenoh}/client-advisory${TLA_CLIENT_SUFFIX:-.json5}:/etc/tla/zenoh/client.json5:ro
    depends_on:
      <<: *after-router
      activemap:
        condition: service_healthy
    healthcheck:
      <<: *health
      test: ["CMD", "tla", "health", "--service", "advisory", "--instance", "advisory-1", "--site", "${TLA_SITE:-demo}"]

  hmi:
    <<: *tla
    command: [hmi, --http, "0.0.0.0:8000", --site, "${TLA_SITE:-demo}"]
    environment:
      <<: *env
    volumes:
      - ${TLA_ZENOH_DIR:-./zenoh}/client-hmi${TLA_CLIENT_SUFFIX:-.json5}:/etc/tla/zenoh/client.json5:ro
    ports:
      - "${TLA_HMI_PORT:-8000}:8000"
    depends_on:
      <<: *after-router
      activemap:
        condition: service_healthy
    healthcheck:
      <<: *health
      test: ["CMD", "python", "-c", "import sys, urllib.request as u; sys.exit(u.urlopen('http://127.0.0.1:8000/healthz', timeout=5).status != 200)"]

  simulator:
    <<: *tla
    profiles: [demo]
    command: [simulate, --loop, --driver, mtla, --site, "${TLA_SITE:-demo}", --instance, sim]
    environment:
      <<: *env
    volumes:
      - ${TLA_ZENOH_DIR:-./zenoh}/client-simulator${TLA_CLIENT_SUFFIX:-.json5}:/etc/tla/zenoh/client.json5:ro
    depends_on:
      <<: *after-router
      advisory-0:
        condition: service_healthy
      advisory-1:
        condition: service_healthy
      hmi:
        condition: service_healthy
    healthcheck:
      <<: *health
      test: ["CMD", "tla", "health", "--service", "simulator", "--instance", "sim", "--site", "${TLA_SITE:-demo}"]

volumes:
  activemap-data:
