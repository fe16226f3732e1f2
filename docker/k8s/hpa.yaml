# Generation is CPU-bound (one busy core per worker), so CPU utilisation tracks load well; the
# queue depth (`/metrics`) would be sharper but needs a custom-metrics adapter.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: duodance
  labels:
    app.kubernetes.io/name: duodance
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: duodance
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      # A song takes tens of seconds to generate: do not remove pods between two bursts.
      stabilizationWindowSeconds: 300
