# Production profile of deploy/compose.yaml: the router listens on TLS only, with client
# certificates (mutual TLS) bound to the user names, and every service connects over TLS.
#
#   docker compose --env-file deploy/tls.env -f deploy/compose.yaml -f deploy/compose.tls.yaml up -d
#
# deploy/tls.env (copy and edit it) names the rendered configuration directory, the credentials
# and the certificates (docs/deploy.md "TLS"). Each container mounts the CA certificate and only
# its own certificate and key; keys must be readable by uid 10001 (the services' user).

services:
  router:
    volumes:
      - ${TLA_TLS_DIR:?set TLA_TLS_DIR}/ca.pem:/etc/zenoh/tls/ca.pem:ro
      - ${TLA_TLS_DIR}/router.pem:/etc/zenoh/tls/router.pem:ro
      - ${TLA_TLS_DIR}/router.key:/etc/zenoh/tls/router.key:ro
  activemap:
    volumes:
      - ${TLA_TLS_DIR}/ca.pem:/etc/tla/tls/ca.pem:ro
      - ${TLA_TLS_DIR}/activemap.pem:/etc/tla/tls/activemap.pem:ro
      - ${TLA_TLS_DIR}/activemap.key:/etc/tla/tls/activemap.key:ro
  advisory-0:
    volumes: &advisory-tls
      - ${TLA_TLS_DIR}/ca.pem:/etc/tla/tls/ca.pem:ro
      - ${TLA_TLS_DIR}/advisory.pem:/etc/tla/tls/advisory.pem:ro
      - ${TLA_TLS_DIR}/advisory.key:/etc/tla/tls/advisory.key:ro
  advisory-1:
    volumes: *advisory-tls
  hmi:
    volumes:
      - ${TLA_TLS_DIR}/ca.pem:/etc/tla/tls/ca.pem:ro
      - ${TLA_TLS_DIR}/hmi.pem:/etc/tla/tls/hmi.pem:ro
      - ${TLA_TLS_DIR}/hmi.key:/etc/tla/tls/hmi.key:ro
  simulator:
    volumes:
      - ${TLA_TLS_DIR}/ca.pem:/etc/tla/tls/ca.pem:ro
      - ${TLA_TLS_DIR}/simulator.pem:/etc/tla/tls/simulator.pem:ro
      - ${TLA_TLS_DIR}/simulator.key:/etc/tla/tls/simulator.key:ro
