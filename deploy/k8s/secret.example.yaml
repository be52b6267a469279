# orientd Kubernetes Secret: the --auth-file (bearer tokens and scopes); replace every digest before applying.
# Prefer creating it from a file kept out of git:
#   kubectl create secret generic orientd-auth --from-file=auth.toml=./auth.toml
# The digests below are placeholders (sha256 of secrets nobody knows), so this
# example grants nothing until they are replaced: `echo -n SECRET | sha256sum`.
apiVersion: v1
kind: Secret
metadata:
  name: orientd-auth
  labels:
    app.kubernetes.io/name: orientd
type: Opaque
stringData:
  auth.toml: |
    # Tokens for orientd (format: deploy/auth.example.toml).
    [[token]]
    name = "ingest"
    sha256 = "0000000000000000000000000000000000000000000000000000000000000001"
    scopes = ["write"]

    [[token]]
    name = "prometheus"
    sha256 = "0000000000000000000000000000000000000000000000000000000000000002"
    scopes = ["read"]

    [[token]]
    name = "operator"
    sha256 = "0000000000000000000000000000000000000000000000000000000000000003"
    scopes = ["read", "write", "admin"]
