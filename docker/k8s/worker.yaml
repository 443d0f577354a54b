# docker/k8s/worker.yaml - rayfarm workers: scale with
#   kubectl scale deployment/rayfarm-worker --replicas=N
#
# Each pod renders with as many threads as its CPU limit (RAYFARM_THREADS
# from limits.cpu) and connects to the master's Service. Workers hold no
# state: a pod that goes away has its bands re-queued by the master.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: rayfarm-worker
  labels:
    app.kubernetes.io/name: rayfarm
    app.kubernetes.io/component: worker
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: rayfarm
      app.kubernetes.io/component: worker
  template:
    metadata:
      labels:
        app.kubernetes.io/name: rayfarm
        app.kubernetes.io/component: worker
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001            # the keys in the Secret volume belong to this group
      terminationGracePeriodSeconds: 10
      containers:
        - name: worker
          image: rayfarm:latest
          imagePullPolicy: IfNotPresent
          args: ["rayfarm-worker"]       # args, not command: the image's tini stays PID 1
          env:
            - name: RAYFARM_MASTER
              value: tcp://rayfarm-master:5555
            - name: RAYFARM_THREADS
              valueFrom:
                resourceFieldRef:
                  resource: limits.cpu
                  divisor: "1"
            - name: RAYFARM_KEYS
              value: /keys
            - name: RAYFARM_KEY_NAME     # the pair worker.pub / worker.key
              value: worker
          # No probe: asking the master needs a client key, which worker pods
          # do not get. `kubectl exec deploy/rayfarm-master -- rayfarm workers
          # --master tcp://127.0.0.1:5555` lists the workers that joined; a
          # worker that cannot reach the master keeps retrying and logs it.
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            limits:
              cpu: "2"
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: keys
              mountPath: /keys
              readOnly: true
      volumes:
        # Only the worker's own pair and the master's public key: the
        # master's secret key and the other members' keys stay out of worker
        # pods. optional: the pods start while the Secret is still empty.
        - name: keys
          secret:
            secretName: rayfarm-keys
            optional: true
            items:
              - {key: master.pub, path: master.pub}
              - {key: worker.pub, path: worker.pub}
              - {key: worker.key, path: worker.key, mode: 0440}
