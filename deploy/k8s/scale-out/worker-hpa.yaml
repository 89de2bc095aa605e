# Worker autoscaling on the queue depth. Every node's /metrics has
#   hsusim_jobs{state="accepted"}   jobs waiting in the shared database (the same on every node)
# Prometheus scrapes the workers (annotations in worker.yaml); prometheus-adapter publishes the
# series as the external metric hsusim_queue_waiting with this rule (its config.yaml):
#   externalRules:
#     - seriesQuery: 'hsusim_jobs{state="accepted"}'
#       metricsQuery: 'max(hsusim_jobs{state="accepted"})'
#       name: {as: "hsusim_queue_waiting"}
# The HPA then keeps about 20 queued jobs per worker pod, between 1 and 20 pods; scaling
# down waits 5 minutes so a pod is not removed between the jobs of one study.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: hsusim-worker
  labels:
    app.kubernetes.io/part-of: hsusim
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: hsusim-worker
  minReplicas: 1
  maxReplicas: 20
  metrics:
    - type: External
      external:
        metric:
          name: hsusim_queue_waiting
        target:
          type: AverageValue
          averageValue: "20"
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
