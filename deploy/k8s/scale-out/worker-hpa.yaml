# Worker autoscaling on the queue depth in the units workers consume. Every node's /metrics has
#   hsusim_queue_units   units of work waiting in the shared database (the same on every node):
#                        each queued job 1, each queued job made of cases (sweep, ride-limit,
#                        study, ...) its number of cases, plus the queued cases of running jobs
# (hsusim_jobs{state="accepted"} counts a 5,000-case study as one job: scaling on it would keep
# one pod for the whole study). Prometheus scrapes the workers (annotations in worker.yaml);
# prometheus-adapter publishes the series as the external metric hsusim_queue_units with this
# rule (its config.yaml):
#   externalRules:
#     - seriesQuery: 'hsusim_queue_units'
#       metricsQuery: 'max(hsusim_queue_units)'
#       name: {as: "hsusim_queue_units"}
# (max, not sum: every node reports the same shared queue.) The HPA then keeps about 20 waiting
# units per worker pod, between 1 and 20 pods; scaling down waits 5 minutes so a pod is not
# removed between the jobs of one study. tests/it_deploy_manifests.py checks this file names
# the metric /metrics exposes.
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
          name: hsusim_queue_units
        target:
          type: AverageValue
          averageValue: "20"
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
