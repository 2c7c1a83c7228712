# The Arena: outside agents play the dataset's splits over one gRPC stream each (50058), seeing
# only their sensors; the episodes run in the simulator's trusted listener and are scored by
# the benchmark's evaluator. Participants, evaluations and every scored episode's actions live
# in Postgres (`tpmddn participants add NAME` against the same TPMDDN_DATABASE_URL). One
# replica: an evaluation's stream is held by the pod that started it.
apiVersion: v1
kind: Service
metadata:
  name: arena
  labels:
    app.kubernetes.io/name: arena
  annotations:
    prometheus.io/scrape: "true"
    prometheus.io/port: "9090"
spec:
  selector:
    app.kubernetes.io/name: arena
  ports:
    - name: grpc
      port: 50058
      targetPort: grpc
      appProtocol: grpc
    - name: metrics
      port: 9090
      targetPort: metrics
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: arena
  labels:
    app.kubernetes.io/name: arena
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: arena
  template:
    metadata:
      labels:
        app.kubernetes.io/name: arena
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
      containers:
        - name: arena
          image: tpmddn
          imagePullPolicy: IfNotPresent
          args:
            - serve
            - arena
            - --listen
            - 0.0.0.0:50058
            - --simulator
            - http://simulator:50057
          ports:
            - name: grpc
              containerPort: 50058
            - name: metrics
              containerPort: 9090
          envFrom:
            - configMapRef:
                name: tpmddn-config
          env:
            - name: TPMDDN_DATABASE_URL
              valueFrom:
                secretKeyRef:
                  name: tpmddn-secrets
                  key: TPMDDN_DATABASE_URL
          startupProbe:
            grpc:
              port: 50058
              service: tpmddn.v1.Arena
            periodSeconds: 2
            failureThreshold: 15
          readinessProbe:
            grpc:
              port: 50058
              service: tpmddn.v1.Arena
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 50058
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: 250m
              memory: 256Mi
            limits:
              memory: 1Gi
