# orientd Kubernetes Services: a headless Service that names each StatefulSet pod (orientd-0.orientd-headless, ...) and a ClusterIP Service for one replica.
# With one replica, clients use the `orientd` Service. With several, streams are
# sharded by stream id at nginx (deploy/nginx/), whose upstreams are the pod
# names from the headless Service: never spread one stream's requests over the
# ClusterIP Service, which balances per connection.
apiVersion: v1
kind: Service
metadata:
  name: orientd-headless
  labels:
    app.kubernetes.io/name: orientd
spec:
  clusterIP: None
  publishNotReadyAddresses: false
  selector:
    app.kubernetes.io/name: orientd
  ports:
    - name: http
      port: 8080
      targetPort: http
      protocol: TCP
---
apiVersion: v1
kind: Service
metadata:
  name: orientd
  labels:
    app.kubernetes.io/name: orientd
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: orientd
  ports:
    - name: http
      port: 8080
      targetPort: http
      protocol: TCP
