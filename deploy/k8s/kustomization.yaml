# kubectl apply -k deploy/k8s   (after creating the Secrets: docs/deploy.md "Kubernetes")
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: tla-edge
resources:
  - namespace.yaml
  - zenoh-router-config.yaml
  - router.yaml
  - activemap.yaml
  - advisory.yaml
  - hmi.yaml
images:
  - name: tla-edge
    newTag: latest
