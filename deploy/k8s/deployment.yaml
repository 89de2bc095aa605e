# hsusimd: one replica (SQLite is a single-writer store), database on the PVC hsusim-data,
# bearer token from the Secret hsusim-token, probes on /readyz and /healthz.
# Create the Secret first:
#   kubectl create secret generic hsusim-token --from-file=token=./hsusim-token
apiVersion: apps/v1
kind: Deployment
metadata:
  name: hsusim
  labels:
    app.kubernetes.io/name: hsusim
spec:
  replicas: 1
  # Recreate, not RollingUpdate: two pods must never open the same database file.
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: hsusim
  template:
    metadata:
      labels:
        app.kubernetes.io/name: hsusim
    spec:
      # SIGTERM drains: running jobs finish within this time, the rest are re-queued.
      terminationGracePeriodSeconds: 60
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: hsusimd
          image: localhost/hsusim:latest
          imagePullPolicy: IfNotPresent
          args:
            - hsusimd
            - --listen
            - 0.0.0.0:8080
            - --db
            - /var/lib/hsusim/hsusim.db
            - --static-dir
            - /usr/share/hsusim/web
            - --token-file
            - /run/secrets/hsusim/token
          ports:
            - name: http
              containerPort: 8080
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 2
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            initialDelaySeconds: 5
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          resources:
            requests:
              cpu: 500m
              memory: 128Mi
            limits:
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop:
                - ALL
          volumeMounts:
            - name: data
              mountPath: /var/lib/hsusim
            - name: token
              mountPath: /run/secrets/hsusim
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: hsusim-data
        - name: token
          secret:
            secretName: hsusim-token
            defaultMode: 0440
        - name: tmp
          emptyDir:
            medium: Memory
            sizeLimit: 64Mi
