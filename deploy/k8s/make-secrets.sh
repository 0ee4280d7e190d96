#!/usr/bin/env sh
# Create (or update) the Secrets and the router ConfigMap of deploy/k8s from a site's own
# credentials and certificates, in namespace tla-edge (or $NAMESPACE).
#
#   deploy/k8s/make-secrets.sh CREDENTIALS_FILE CERT_DIR RENDER_DIR
#
# CREDENTIALS_FILE  the router's user:password dictionary
# CERT_DIR          deploy/zenoh/make-certs.sh output (ca.pem, router.*, <user>.pem/.key)
# RENDER_DIR        python deploy/zenoh/render.py --credentials CREDENTIALS_FILE --tls \
#                     --out RENDER_DIR --router-endpoint tls/tla-router:7447
#
# Writes: ConfigMap tla-zenoh-router (RENDER_DIR/router-tls.json5), Secrets
# tla-zenoh-credentials, tla-zenoh-router-tls, and tla-zenoh-<role> for activemap, advisory,
# hmi (client.json5, ca.pem, <role>.pem, <role>.key). Set DRY_RUN=1 to print the manifests.
set -eu
if [ "$#" -ne 3 ]; then sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; exit 2; fi
creds=$1 certs=$2 render=$3
ns=${NAMESPACE:-tla-edge}

apply() {
    if [ "${DRY_RUN:-}" = 1 ]; then cat; echo '---'; else kubectl apply -f -; fi
}

kubectl -n "$ns" create configmap tla-zenoh-router \
    --from-file=router.json5="$render/router-tls.json5" --dry-run=client -o yaml | apply
kubectl -n "$ns" create secret generic tla-zenoh-credentials \
    --from-file=credentials.txt="$creds" --dry-run=client -o yaml | apply
kubectl -n "$ns" create secret generic tla-zenoh-router-tls \
    --from-file=ca.pem="$certs/ca.pem" --from-file=router.pem="$certs/router.pem" \
    --from-file=router.key="$certs/router.key" --dry-run=client -o yaml | apply
for role in activemap advisory hmi; do
    kubectl -n "$ns" create secret generic "tla-zenoh-$role" \
        --from-file=client.json5="$render/client-$role.tls.json5" \
        --from-file=ca.pem="$certs/ca.pem" \
        --from-file="$role.pem=$certs/$role.pem" --from-file="$role.key=$certs/$role.key" \
        --dry-run=client -o yaml | apply
done
