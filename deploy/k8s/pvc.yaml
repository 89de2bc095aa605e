# The SQLite database (WAL mode) needs one writer on a local-semantics file system:
# ReadWriteOnce, and the Deployment runs exactly one replica with the Recreate strategy.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: hsusim-data
  labels:
    app.kubernetes.io/name: hsusim
spec:
  accessModes:
    - ReadWriteOnce
  resources:
    requests:
      storage: 2Gi
