# docker compose -f docker/compose.yaml up --build          one server, results on a volume
# docker compose -f docker/compose.yaml --profile s3 up    + two replicas sharing a MinIO bucket
# The page and the API are then at http://localhost:8080 (and :8081, :8082 for the replicas).
name: duodance

x-server: &server
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: duodance:0.1.0
  restart: unless-stopped
  read_only: true
  tmpfs:
    - /tmp
  cpus: 2
  mem_limit: 2g
  # SIGTERM, then DUODANCE_SHUTDOWN_GRACE_S (20 s) for running jobs, then SIGKILL.
  stop_grace_period: 30s

services:
  duodance:
    <<: *server
    ports:
      - "8080:8080"
    environment:
      DUODANCE_LOG_FORMAT: text
    volumes:
      - results:/var/lib/duodance

  minio:
    profiles: [s3]
    image: minio/minio:RELEASE.2025-04-22T22-12-26Z
    command: ["server", "/data"]
    environment:
      MINIO_ROOT_USER: duodance
      MINIO_ROOT_PASSWORD: duodance-local-only
    volumes:
      - bucket:/data
    healthcheck:
      test: ["CMD", "mc", "ready", "local"]
      interval: 5s
      retries: 10

  create-bucket:
    profiles: [s3]
    image: minio/mc:RELEASE.2025-04-16T18-13-26Z
    depends_on:
      minio:
        condition: service_healthy
    entrypoint: ["/bin/sh", "-c"]
    command:
      - mc alias set local http://minio:9000 duodance duodance-local-only && mc mb --ignore-existing local/duodance-results

  replica-a: &replica
    <<: *server
    profiles: [s3]
    depends_on:
      create-bucket:
        condition: service_completed_successfully
    ports:
      - "8081:8080"
    environment:
      DUODANCE_STORE_URL: s3://duodance-results/compose
      AWS_ENDPOINT_URL: http://minio:9000
      AWS_ALLOW_HTTP: "true"
      AWS_REGION: us-east-1
      AWS_ACCESS_KEY_ID: duodance
      AWS_SECRET_ACCESS_KEY: duodance-local-only

  replica-b:
    <<: *replica
    ports:
      - "8082:8080"

volumes:
  results:
  bucket:
