# The zenohd router of the site: TLS listener with client certificates, user/password
# authentication and access control (ConfigMap tla-zenoh-router = deploy/zenoh/router-tls.json5).
# Secrets (docs/deploy.md "Kubernetes"): tla-zenoh-credentials (credentials.txt) and
# tla-zenoh-router-tls (ca.pem, router.pem, router.key).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: tla-router
  labels: &labels
    app.kubernetes.io/name: tla-router
    app.kubernetes.io/part-of: tla-edge
    app.kubernetes.io/component: router
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: tla-router
  template:
    metadata:
      labels: *labels
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: zenohd
          image: eclipse/zenoh:1.10.2
          args: ["-c", "/etc/zenoh/router.json5"]
          env:
            - name: RUST_LOG
              value: info
          ports:
            - name: zenoh
              containerPort: 7447
              protocol: TCP
          readinessProbe:
            tcpSocket:
              port: zenoh
            periodSeconds: 5
          livenessProbe:
            tcpSocket:
              port: zenoh
            periodSeconds: 20
            failureThreshold: 3
          resources:
            requests: {cpu: 100m, memory: 64Mi}
            limits: {memory: 512Mi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: config
              mountPath: /etc/zenoh/router.json5
              subPath: router.json5
              readOnly: true
            - name: credentials
              mountPath: /etc/zenoh/credentials.txt
              subPath: credentials.txt
              readOnly: true
            - name: tls
              mountPath: /etc/zenoh/tls
              readOnly: true
      volumes:
        - name: config
          configMap:
            name: tla-zenoh-router
        - name: credentials
          secret:
            secretName: tla-zenoh-credentials
            defaultMode: 0440
        - name: tls
          secret:
            secretName: tla-zenoh-router-tls
            defaultMode: 0440
---
# In-cluster services connect to tls/tla-router:7447 (a name in the router certificate).
apiVersion: v1
kind: Service
metadata:
  name: tla-router
  labels:
    app.kubernetes.io/part-of: tla-edge
    app.kubernetes.io/component: router
spec:
  selector:
    app.kubernetes.io/name: tla-router
  ports:
    - name: zenoh
      port: 7447
      targetPort: zenoh
      protocol: TCP
---
# Traffic-light controllers and vehicles outside the cluster: put the address this gets into
# the router certificate (make-certs.sh ROUTER_NAMES) and the devices' client files.
apiVersion: v1
kind: Service
metadata:
  name: tla-router-public
  labels:
    app.kubernetes.io/part-of: tla-edge
    app.kubernetes.io/component: router
spec:
  type: LoadBalancer
  selector:
    app.kubernetes.io/name: tla-router
  ports:
    - name: zenoh
      port: 7447
      targetPort: zenoh
      protocol: TCP
