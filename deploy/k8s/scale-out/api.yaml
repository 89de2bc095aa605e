# hsusim api nodes (--role api): any number of replicas behind the Service hsusim; they keep
# no job state of their own, so any replica answers for any job and rolling updates are safe.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: hsusim-api
  labels:
    app.kubernetes.io/name: hsusim-api
    app.kubernetes.io/part-of: hsusim
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: hsusim-api
  template:
    metadata:
      labels:
        app.kubernetes.io/name: hsusim-api
        app.kubernetes.io/part-of: hsusim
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
          args: ["hsusimd", "--role", "api", "--listen", "0.0.0.0:8080",
                 "--static-dir", "/usr/share/hsusim/web"]
          env:
            - name: HSUSIM_DB
              valueFrom:
                secretKeyRef: {name: hsusim-db, key: uri}
          ports:
            - name: http
              containerPort: 8080
          readinessProbe:      # 503 while the database is unreachable or the node drains
            httpGet: {path: /readyz, port: http}
            periodSeconds: 5
          livenessProbe:
            httpGet: {path: /healthz, port: http}
            periodSeconds: 10
          resources:
            requests: {cpu: 250m, memory: 128Mi}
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
---
apiVersion: v1
kind: Service
metadata:
  name: hsusim
  labels:
    app.kubernetes.io/part-of: hsusim
spec:
  selector:
    app.kubernetes.io/name: hsusim-api
  ports:
    - name: http
      port: 8080
      targetPort: http
