# docker/k8s/secret.yaml - CURVE keys for the farm, mounted at /keys in the
# master and every worker (RAYFARM_KEYS=/keys).
#
# Fill it from a directory written by `rayfarm keygen DIR worker client`
# (master.pub/.key, worker.pub/.key, client.pub/.key):
#   kubectl create secret generic rayfarm-keys --from-file=DIR --dry-run=client -o yaml \
#     | kubectl apply -f -
# The master pod mounts all of it (its pair and the allowlist: every .pub);
# worker pods mount only master.pub and the worker pair. The keys take effect
# once the master is started with --keys (see docs/deploy.md); until then
# this Secret may stay empty.
apiVersion: v1
kind: Secret
metadata:
  name: rayfarm-keys
  labels:
    app.kubernetes.io/name: rayfarm
    app.kubernetes.io/part-of: rayfarm
type: Opaque
data: {}
