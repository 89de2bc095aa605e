# PostgreSQL 15 for hsusim (image localhost/hsusim-postgres:15 from deploy/Containerfile.postgres,
# Debian's postgresql-15): one replica StatefulSet with its data on a PersistentVolumeClaim,
# and the Service hsusim-postgres the nodes connect to. Replace with an external database by
# pointing the Secret hsusim-db's `uri` at it and not applying this file.
apiVersion: v1
kind: Service
metadata:
  name: hsusim-postgres
  labels:
    app.kubernetes.io/name: hsusim-postgres
spec:
  selector:
    app.kubernetes.io/name: hsusim-postgres
  ports:
    - name: postgres
      port: 5432
      targetPort: postgres
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: hsusim-postgres
  labels:
    app.kubernetes.io/name: hsusim-postgres
spec:
  serviceName: hsusim-postgres
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: hsusim-postgres
  template:
    metadata:
      labels:
        app.kubernetes.io/name: hsusim-postgres
    spec:
      terminationGracePeriodSeconds: 60
      automountServiceAccountToken: false
      securityContext:
        fsGroup: 999     # postgres in Debian's package
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: postgres
          image: localhost/hsusim-postgres:15
          imagePullPolicy: IfNotPresent
          env:
            - name: POSTGRES_DB
              value: hsusim
            - name: POSTGRES_USER
              value: hsusim
            - name: POSTGRES_PASSWORD_FILE
              value: /run/secrets/hsusim-db/password
            - name: PGDATA
              value: /var/lib/postgresql/data/pgdata   # a subfolder: the volume root has lost+found
          ports:
            - name: postgres
              containerPort: 5432
          readinessProbe:
            exec:
              command: ["pg_isready", "-h", "127.0.0.1", "-q"]
            periodSeconds: 5
          livenessProbe:
            exec:
              command: ["pg_isready", "-h", "127.0.0.1", "-q"]
            periodSeconds: 10
            failureThreshold: 6
          resources:
            requests: {cpu: 500m, memory: 512Mi}
          securityContext:
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /var/lib/postgresql/data
            - name: db-secret
              mountPath: /run/secrets/hsusim-db
              readOnly: true
      volumes:
        - name: db-secret
          secret:
            secretName: hsusim-db
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 10Gi
