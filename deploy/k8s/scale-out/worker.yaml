# hsusim worker nodes (--role worker): they claim jobs from the database with leases, serve
# only /healthz, /readyz and /metrics (port 8080, for the probes and Prometheus), and may be
# killed at any time (a killed worker's jobs return to the queue when their lease expires).
# SIGTERM drains: running jobs get the grace period, the rest are re-queued at once.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: hsusim-worker
  labels:
    app.kubernetes.io/name: hsusim-worker
    app.kubernetes.io/part-of: hsusim
spec:
  replicas: 3
  selector:
    matchLabels:
      app.kubernetes.io/name: hsusim-worker
  template:
    metadata:
      labels:
        app.kubernetes.io/name: hsusim-worker
        app.kubernetes.io/part-of: hsusim
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      terminationGracePeriodSeconds: 60
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: hsusimd
          image: localhost/hsusim:latest
          imagePullPolicy: IfNotPresent
          # --workers: threads per pod; match the CPU request
          args: ["hsusimd", "--role", "worker", "--listen", "0.0.0.0:8080", "--workers", "2",
                 "--lease", "30", "--grace", "50"]
          env:
            - name: HSUSIM_DB
              valueFrom:
                secretKeyRef: {name: hsusim-db, key: uri}
          ports:
            - name: http
              containerPort: 8080
          readinessProbe:
            httpGet: {path: /readyz, port: http}
            periodSeconds: 5
          livenessProbe:
            httpGet: {path: /healthz, port: http}
            periodSeconds: 10
          resources:
            requests: {cpu: "2", memory: 256Mi}
          securityContext:
            readOnlyRootFilesystem: true
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: tmp
          emptyDir: {}
