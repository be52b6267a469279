# orientd Kubernetes StatefulSet with the shm sidecar pattern: a local shared-memory client container shares the pod's Memory emptyDir at /dev/shm (and /tmp) with orientd.
# Optional variant of ../statefulset.yaml (apply one of the two, not both): identical except for the
# `shm-client` container, a placeholder for your own iceoryx2 client (deploy/README.md).
# Both containers run as the same user, so the client can open orientd's segments.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: orientd
  labels:
    app.kubernetes.io/name: orientd
spec:
  serviceName: orientd-headless
  replicas: 1
  podManagementPolicy: Parallel
  selector:
    matchLabels:
      app.kubernetes.io/name: orientd
  template:
    metadata:
      labels:
        app.kubernetes.io/name: orientd
      annotations:
        # /metrics needs a `read` token when auth is on: the scrape job must
        # send one (authorization.credentials_file), see deploy/README.md.
        prometheus.io/scrape: "true"
        prometheus.io/path: /metrics
        prometheus.io/port: "8080"
    spec:
      # SIGTERM -> stop accepting, finish requests, flush state, exit 0.
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
        fsGroup: 65532
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: orientd
          image: orientd:0.1.0
          imagePullPolicy: IfNotPresent
          args: ["--config", "/etc/orientd/orientd.toml"]
          ports:
            - name: http
              containerPort: 8080
              protocol: TCP
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            failureThreshold: 2
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            initialDelaySeconds: 5
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: 1500m # 1,000 streams x 100 Hz in 10-sample batches: ~10k req/s, ~1.4 cores (BENCHMARKS.md soak)
              memory: 256Mi
            limits:
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /var/lib/orientd
            - name: config
              mountPath: /etc/orientd/orientd.toml
              subPath: orientd.toml
              readOnly: true
            - name: auth
              mountPath: /etc/orientd/auth
              readOnly: true
            # Shared memory (iceoryx2): segments in /dev/shm, service files in /tmp.
            - name: dshm
              mountPath: /dev/shm
            - name: iceoryx2
              mountPath: /tmp
        - name: shm-client
          image: registry.example/your-shm-client:1.0.0 # placeholder: your iceoryx2 client
          imagePullPolicy: IfNotPresent
          resources:
            requests:
              cpu: 100m
              memory: 64Mi
            limits:
              memory: 256Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: dshm
              mountPath: /dev/shm
            - name: iceoryx2
              mountPath: /tmp
      volumes:
        - name: config
          configMap:
            name: orientd-config
        - name: auth
          secret:
            secretName: orientd-auth
            defaultMode: 0440
            items:
              - key: auth.toml
                path: auth.toml
        - name: dshm
          emptyDir:
            medium: Memory
            sizeLimit: 256Mi
        - name: iceoryx2
          emptyDir:
            sizeLimit: 16Mi
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 1Gi
