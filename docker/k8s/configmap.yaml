# Settings of `duodance serve` for the cluster, as DUODANCE_* environment variables (every flag
# has one; docs/cli.md lists them). S3 credentials do not belong here: put AWS_ACCESS_KEY_ID and
# AWS_SECRET_ACCESS_KEY in the Secret `duodance-s3` (or use the pod's cloud identity).
apiVersion: v1
kind: ConfigMap
metadata:
  name: duodance-config
  labels:
    app.kubernetes.io/name: duodance
data:
  DUODANCE_LOG_FORMAT: json
  # Replicas are stateless: job records and results live in one bucket that every pod shares.
  DUODANCE_STORE_URL: s3://duodance-results/prod
  # Waiting generations per pod beyond the running ones; past it, 503 + Retry-After at once, and
  # the HorizontalPodAutoscaler sees the CPU load and adds pods.
  DUODANCE_QUEUE_CAPACITY: "4"
  DUODANCE_MAX_AUDIO_S: "600"
  # Keep below terminationGracePeriodSeconds minus the preStop pause (deployment.yaml).
  DUODANCE_SHUTDOWN_GRACE_S: "20"
  AWS_REGION: eu-west-1
  # For a non-AWS S3 server (MinIO, Ceph RGW, …), uncomment and point at it:
  # AWS_ENDPOINT_URL: http://minio.storage.svc:9000
  # AWS_ALLOW_HTTP: "true"
