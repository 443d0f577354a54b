# docker/k8s/secret.yaml - CURVE keys for the farm, mounted at /keys in the
# master and every worker (RAYFARM_KEYS=/keys).
#
# Replace this placeholder by the real thing before `kubectl apply -f
# docker/k8s/` (applying the empty placeholder again would wipe the keys),
# from a directory written by `rayfarm keygen DIR` (master, worker and
# client pairs), and keep the result out of version control:
#   kubectl create secret generic rayfarm-keys --from-file=DIR --dry-run=client -o yaml \
#     > docker/k8s/secret.yaml
# The master pod mounts all of it (its pair and the allowlist: every .pub);
# worker pods mount only master.pub and the worker pair. The keys take effect
# once the master is started with --keys, which the master pod does as soon
# as master.pub is in the Secret; while it is empty the master refuses to
# start (unless RAYFARM_INSECURE=1 in master.yaml). See docs/deploy.md.
apiVersion: v1
kind: Secret
metadata:
  name: rayfarm-keys
  labels:
    app.kubernetes.io/name: rayfarm
    app.kubernetes.io/part-of: rayfarm
type: Opaque
data: {}
