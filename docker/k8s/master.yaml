# docker/k8s/master.yaml - the rayfarm master: one pod and its Service.
#
# Workers and clients reach it at tcp://rayfarm-master:5555 inside the
# cluster; from a laptop: kubectl port-forward svc/rayfarm-master 5555:5555
# and submit to tcp://127.0.0.1:5555. The image is docker/Dockerfile's
# (docker build -f docker/Dockerfile -t rayfarm:latest .; push it to your
# registry and change "image" below).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: rayfarm-master
  labels:
    app.kubernetes.io/name: rayfarm
    app.kubernetes.io/component: master
spec:
  replicas: 1                 # one master per farm
  strategy:
    type: Recreate            # never two masters at once
  selector:
    matchLabels:
      app.kubernetes.io/name: rayfarm
      app.kubernetes.io/component: master
  template:
    metadata:
      labels:
        app.kubernetes.io/name: rayfarm
        app.kubernetes.io/component: master
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: master
          image: rayfarm:latest
          imagePullPolicy: IfNotPresent
          # CURVE is on (--keys /keys) as soon as the Secret holds master.pub.
          args:
            - sh
            - -c
            - |
              set -- --bind 'tcp://*:5555' --state /var/lib/rayfarm
              if [ -f /keys/master.pub ]; then set -- "$@" --keys /keys; fi
              exec rayfarm-master "$@"
          env:
            - name: RAYFARM_KEYS
              value: /keys
            # Without keys in the Secret the master refuses to listen beyond
            # loopback; "1" runs it without CURVE (a trusted cluster network only).
            - name: RAYFARM_INSECURE
              value: "0"
          ports:
            - name: farm
              containerPort: 5555
              protocol: TCP
          readinessProbe:
            tcpSocket:
              port: farm
            periodSeconds: 5
          livenessProbe:
            exec:
              command: ["rayfarm", "status", "--master", "tcp://127.0.0.1:5555", "--timeout", "5"]
            initialDelaySeconds: 5
            periodSeconds: 20
            timeoutSeconds: 10
          resources:
            requests:
              cpu: 250m
              memory: 512Mi
            limits:
              memory: 4Gi       # assembled images and scene bundles
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: keys
              mountPath: /keys
              readOnly: true
            - name: state
              mountPath: /var/lib/rayfarm
      volumes:
        - name: keys
          secret:
            secretName: rayfarm-keys
            optional: true          # starts while the Secret is still empty
            defaultMode: 0440       # group 10001 (fsGroup) reads the keys
        - name: state
          emptyDir: {}          # a PersistentVolumeClaim keeps finished images across restarts
---
apiVersion: v1
kind: Service
metadata:
  name: rayfarm-master
  labels:
    app.kubernetes.io/name: rayfarm
    app.kubernetes.io/component: master
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: rayfarm
    app.kubernetes.io/component: master
  ports:
    - name: farm
      port: 5555
      targetPort: farm
      protocol: TCP
