apiVersion: v1
kind: Namespace
metadata:
  name: tla-edge
  labels:
    app.kubernetes.io/part-of: tla-edge
    pod-security.kubernetes.io/enforce: restricted
