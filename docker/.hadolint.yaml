# hadolint configuration for docker/Dockerfile (scripts/ci/60-docker-lint.sh).
failure-threshold: warning
ignored:
  # Pinning Debian package versions (ca-certificates) breaks the build at every security update
  # of bookworm; the base image tag pins the release instead.
  - DL3008
