# The database URI every hsusim node reads (HSUSIM_DB) and the PostgreSQL password, as one
# Secret. For an external database (a managed PostgreSQL), set only `uri` to its URI (libpq
# form, e.g. postgresql://hsusim:PASSWORD@db.example:5432/hsusim?sslmode=require) and do not
# apply postgres.yaml. Create it from values rather than committing them:
#   kubectl create secret generic hsusim-db \
#     --from-literal=password="$PW" \
#     --from-literal=uri="postgresql://hsusim:$PW@hsusim-postgres:5432/hsusim"
apiVersion: v1
kind: Secret
metadata:
  name: hsusim-db
  labels:
    app.kubernetes.io/part-of: hsusim
type: Opaque
stringData:
  password: change-me
  uri: postgresql://hsusim:change-me@hsusim-postgres:5432/hsusim
