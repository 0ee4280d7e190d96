# The active map: one instance per site, its SQLite database (friction cells, speed limits) on
# a persistent volume. Secret tla-zenoh-activemap: client.json5 (render.py --tls), ca.pem,
# activemap.pem, activemap.key.
apiVersion: v1
kind: Service
metadata:
  name: tla-activemap
  labels:
    app.kubernetes.io/part-of: tla-edge
    app.kubernetes.io/component: activemap
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: tla-activemap
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: tla-activemap
  labels: &labels
    app.kubernetes.io/name: tla-activemap
    app.kubernetes.io/part-of: tla-edge
    app.kubernetes.io/component: activemap
spec:
  serviceName: tla-activemap
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: tla-activemap
  template:
    metadata:
      labels: *labels
    spec:
      securityContext: &pod-security
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: activemap
          image: tla-edge:latest
          imagePullPolicy: IfNotPresent
          args:
            - activemap
            - --map
            - /usr/share/tla/scenarios/paper-corridor-4tl.json
            - --db
            - /var/lib/tla/activemap.db
            - --site
            - $(TLA_SITE)
            - --instance
            - $(POD_NAME)
          env: &zenoh-env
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
              value: activemap
            - name: TLA_HEALTH_INSTANCE
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          readinessProbe: &probe
            exec:
              command: ["tla", "health"]
            initialDelaySeconds: 10
            periodSeconds: 15
            timeoutSeconds: 10
          livenessProbe:
            <<: *probe
            initialDelaySeconds: 60
            periodSeconds: 30
            failureThreshold: 4
          resources:
            requests: {cpu: 200m, memory: 256Mi}
            limits: {memory: 1Gi}
          securityContext: &container-security
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /var/lib/tla
            - name: zenoh
              mountPath: /etc/tla/tls
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: zenoh
          secret:
            secretName: tla-zenoh-activemap
            defaultMode: 0440
        - name: tmp
          emptyDir: {}
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 1Gi
