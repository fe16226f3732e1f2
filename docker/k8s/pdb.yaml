# Voluntary disruptions (node drains, upgrades) keep at least one pod serving; jobs running on a
# drained pod end as failed-and-retryable (`interrupted`) and any other pod answers for them.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: duodance
  labels:
    app.kubernetes.io/name: duodance
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: duodance
