# syntax=docker/dockerfile:1.7
# DuoDance server image. Build from the repository root:
#   docker build -f docker/Dockerfile -t duodance .
# Stages: the ONNX Runtime library from the pinned PyPI wheel → the release binary → a slim,
# non-root runtime with the models baked in. Configuration is by DUODANCE_* environment
# variables (every `duodance serve` flag has one; docs/cli.md lists them).

ARG RUST_VERSION=1.95
ARG DEBIAN_RELEASE=bookworm

# --- ONNX Runtime: the same pinned wheel and checksum as a developer machine -------------------
FROM python:3.11-slim-${DEBIAN_RELEASE} AS onnxruntime
WORKDIR /src
COPY scripts/fetch-onnxruntime.sh scripts/
RUN scripts/fetch-onnxruntime.sh \
 && cp -L .ort/libonnxruntime.so /libonnxruntime.so

# --- Release build ----------------------------------------------------------------------------
FROM rust:${RUST_VERSION}-slim-${DEBIAN_RELEASE} AS build
WORKDIR /src
COPY Cargo.toml Cargo.lock ./
COPY .cargo .cargo
# Not server/models: a new model must not rebuild the binary.
COPY server/Cargo.toml server/
COPY server/src server/src
COPY server/crates server/crates
COPY server/web server/web
COPY tests/support tests/support
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked -p duodance \
 && cp target/release/duodance /duodance

# --- Runtime ----------------------------------------------------------------------------------
FROM debian:${DEBIAN_RELEASE}-slim AS runtime
# ca-certificates: TLS to an S3 endpoint. Nothing else: the health check uses bash's /dev/tcp.
RUN apt-get update \
 && apt-get install -y --no-install-recommends ca-certificates \
 && rm -rf /var/lib/apt/lists/* \
 && groupadd --system --gid 10001 duodance \
 && useradd --system --uid 10001 --gid duodance --home-dir /var/lib/duodance --shell /usr/sbin/nologin duodance \
 && install -d -o duodance -g duodance /var/lib/duodance

COPY --from=onnxruntime /libonnxruntime.so /opt/duodance/lib/libonnxruntime.so
COPY --from=build /duodance /usr/local/bin/duodance
# Models are part of the image so a replica starts without fetching anything.
ARG MODELS=server/models
COPY ${MODELS} /opt/duodance/models
COPY docker/entrypoint.sh /usr/local/bin/duodance-entrypoint

ENV ORT_DYLIB_PATH=/opt/duodance/lib/libonnxruntime.so \
    DUODANCE_LISTEN=0.0.0.0:8080 \
    DUODANCE_MODELS_DIR=/opt/duodance/models \
    DUODANCE_DATA_DIR=/var/lib/duodance \
    DUODANCE_LOG_FORMAT=json

USER 10001:10001
WORKDIR /var/lib/duodance
VOLUME ["/var/lib/duodance"]
EXPOSE 8080
# Liveness only (the process answers HTTP); readiness (models loaded) is /readyz for orchestrators.
HEALTHCHECK --interval=15s --timeout=3s --start-period=30s --retries=3 \
  CMD ["duodance-entrypoint", "healthcheck"]
ENTRYPOINT ["duodance-entrypoint"]
CMD ["serve"]
