# orientd container image: multi-stage build (Rust toolchain, then a distroless runtime), non-root, volumes, /healthz healthcheck.
#
# Build from the repository root (BuildKit reads Dockerfile.dockerignore beside this file):
#   docker build -f deploy/docker/Dockerfile -t orientd:0.1.0 .
# Run (the auth file is required because the container listens on 0.0.0.0):
#   docker run -d --name orientd -p 8080:8080 \
#     -v orientd-data:/var/lib/orientd \
#     -v "$PWD/auth.toml:/etc/orientd/auth/auth.toml:ro" \
#     --shm-size=256m orientd:0.1.0
#
# Volumes:
# - /var/lib/orientd: the data dir (stream state survives restarts). Declared
#   below; owned by the runtime user, so a fresh named volume is writable.
# - /dev/shm: iceoryx2 shared-memory segments. Docker always mounts its own
#   tmpfs there (64 MiB unless --shm-size), so it is not a VOLUME; a local
#   shared-memory client container joins with `--ipc=container:orientd` (or
#   both use --ipc=shareable/host) and shares /tmp (iceoryx2's service files),
#   e.g. `-v orientd-iox:/tmp` on both. Without shm clients, pass --no-shm.

FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p orientd
RUN install -D -m 0755 target/release/orientd /out/usr/local/bin/orientd \
 && install -d -m 0700 /out/var/lib/orientd \
 && install -D -m 0644 deploy/docker/orientd.toml /out/etc/orientd/orientd.toml

# A static busybox, for its wget only: the healthcheck needs an HTTP client.
FROM busybox:1.36.1-musl AS busybox

FROM gcr.io/distroless/cc-debian12:nonroot
LABEL org.opencontainers.image.title="orientd" \
      org.opencontainers.image.description="Gyro streams in, exact attitudes out" \
      org.opencontainers.image.licenses="Apache-2.0"
COPY --from=build /out/usr/local/bin/orientd /usr/local/bin/orientd
COPY --from=build /out/etc/orientd/orientd.toml /etc/orientd/orientd.toml
COPY --from=build --chown=65532:65532 /out/var/lib/orientd /var/lib/orientd
COPY --from=busybox /bin/wget /usr/local/bin/wget
USER 65532:65532
EXPOSE 8080
VOLUME ["/var/lib/orientd"]
STOPSIGNAL SIGTERM
HEALTHCHECK --interval=10s --timeout=3s --start-period=5s --retries=3 \
  CMD ["/usr/local/bin/wget", "-q", "-O", "/dev/null", "http://127.0.0.1:8080/healthz"]
ENTRYPOINT ["/usr/local/bin/orientd"]
CMD ["--config", "/etc/orientd/orientd.toml"]
