# The browser HMI (driver view /vehicle/{id}, operator view /), read-only on the key space.
# Secret tla-zenoh-hmi: client.json5 (render.py --tls), ca.pem, hmi.pem, hmi.key.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: tla-hmi
  labels: &labels
    app.kubernetes.io/name: tla-hmi
    app.kubernetes.io/part-of: tla-edge
    app.kubernetes.io/component: hmi
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: tla-hmi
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
        - name: hmi
          image: tla-edge:latest
          imagePullPolicy: IfNotPresent
          args: ["hmi", "--http", "0.0.0.0:8000", "--site", "$(TLA_SITE)"]
          env:
            - name: TLA_SITE
              value: demo
            - name: TLA_HMI_INSTANCE
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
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
          ports:
            - name: http
              containerPort: 8000
              protocol: TCP
          readinessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            initialDelaySeconds: 30
            periodSeconds: 20
          resources:
            requests: {cpu: 100m, memory: 192Mi}
            limits: {memory: 1Gi}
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
            secretName: tla-zenoh-hmi
            defaultMode: 0440
        - name: data
          emptyDir: {}
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: tla-hmi
  labels:
    app.kubernetes.io/part-of: tla-edge
    app.kubernetes.io/component: hmi
spec:
  selector:
    app.kubernetes.io/name: tla-hmi
  ports:
    - name: http
      port: 80
      targetPort: http
      protocol: TCP
