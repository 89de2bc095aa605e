# Cluster-internal access to the API and dashboard; expose it through an Ingress with TLS.
apiVersion: v1
kind: Service
metadata:
  name: hsusim
  labels:
    app.kubernetes.io/name: hsusim
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: hsusim
  ports:
    - name: http
      port: 8080
      targetPort: http
