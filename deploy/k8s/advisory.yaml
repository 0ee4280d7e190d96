# The advisory service, N shards: pod k of the StatefulSet serves the vehicles with
# crc32(id) mod N == k (--shard k/N, k from the pod-index label, Kubernetes >= 1.28). To scale,
# change `replicas` AND `SHARD_COUNT` together (docs/deploy.md "Scaling the advisory").
# Secret tla-zenoh-advisory: client.json5 (render.py --tls), ca.pem, advisory.pem, advisory.key.
apiVersion: v1
kind: Service
metadata:
  name: tla-advisory
  labels:
    app.kubernetes.io/part-of: tla-edge
    app.kubernetes.io/component: advisory
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: tla-advisory
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: tla-advisory
  labels: &labels
    app.kubernetes.io/name: tla-advisory
    app.kubernetes.io/part-of: tla-edge
    app.kubernetes.io/component: advisory
spec:
  serviceName: tla-advisory
  replicas: 2
  podManagementPolicy: Parallel
  selector:
    matchLabels:
      app.kubernetes.io/name: tla-advisory
  template:
    metadata:
      labels: *labels
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: advisory
          image: tla-edge:latest
          imagePullPolicy: IfNotPresent
          args:
            - advisory
            - --site
            - $(TLA_SITE)
            - --shard
            - $(SHARD_INDEX)/$(SHARD_COUNT)
            - --workers
            - "2"
            - --instance
            - $(POD_NAME)
          env:
            - name: SHARD_COUNT
              value: "2"
            - name: SHARD_INDEX
              valueFrom:
                fieldRef:
                  fieldPath: metadata.labels['apps.kubernetes.io/pod-index']
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
            - name: TLA_SITE
              value: demo
            - name: TLA_ZENOH_CONFIG
              value: /etc/tla/tls/client.json5
            - name: TLA_MODE
              value: client
            - name: TLA_CONNECT
              value: tls/tla-router:7447
            - name: TLA_MULTICAST
              value: "false"
            - name: TLA_LOG_LEVEL
              value: INFO
            - name: TLA_HEALTH_SERVICE
              value: advisory
            - name: TLA_HEALTH_INSTANCE
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          readinessProbe:
            exec:
              command: ["tla", "health"]
            initialDelaySeconds: 10
            periodSeconds: 15
            timeoutSeconds: 10
          livenessProbe:
            exec:
              command: ["tla", "health"]
            initialDelaySeconds: 60
            periodSeconds: 30
            timeoutSeconds: 10
            failureThreshold: 4
          resources:
            requests: {cpu: 500m, memory: 512Mi}
            limits: {memory: 2Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: zenoh
              mountPath: /etc/tla/tls
              readOnly: true
            - name: data
              mountPath: /var/lib/tla
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: zenoh
          secret:
            secretName: tla-zenoh-advisory
            defaultMode: 0440
        - name: data
          emptyDir: {}
        - name: tmp
          emptyDir: {}
