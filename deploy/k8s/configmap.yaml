# orientd Kubernetes ConfigMap: the daemon's TOML config (--config), as in deploy/orientd.toml but for a pod.
apiVersion: v1
kind: ConfigMap
metadata:
  name: orientd-config
  labels:
    app.kubernetes.io/name: orientd
data:
  orientd.toml: |
    # orientd in Kubernetes: every key mirrors a flag (see deploy/orientd.toml).
    # A non-loopback listener needs the auth file (mounted from the Secret).
    listen = "0.0.0.0:8080"
    data_dir = "/var/lib/orientd"
    auth_file = "/etc/orientd/auth/auth.toml"
    durability = "snapshot"
    snapshot_interval_ms = 100
    max_body_bytes = 8388608
    request_timeout_ms = 30000
    max_streams = 1000000
    shm_prefix = "orientd"
    log = "info"
