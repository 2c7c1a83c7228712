# The simulator: sessions live in its memory, so it runs as one replica unless its clients
# keep each session on one pod (see docs/deploy.md). It listens for agents on 50051 (no ground
# truth) and for the evaluator on 50057 (the trusted listener: GetSceneInfo, GeodesicDistance),
# which the NetworkPolicy at the end opens to the orchestrator and the leaderboard only.
apiVersion: v1
kind: Service
metadata:
  name: simulator
  labels:
    app.kubernetes.io/name: simulator
  annotations:
    prometheus.io/scrape: "true"
    prometheus.io/port: "9090"
spec:
  selector:
    app.kubernetes.io/name: simulator
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: grpc
    # The trusted listener (ground truth): reachable only from the orchestrator and the
    # leaderboard (the NetworkPolicy below).
    - name: grpc-trusted
      port: 50057
      targetPort: grpc-trusted
      appProtocol: grpc
    - name: metrics
      port: 9090
      targetPort: metrics
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: simulator
  labels:
    app.kubernetes.io/name: simulator
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: simulator
  template:
    metadata:
      labels:
        app.kubernetes.io/name: simulator
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
      containers:
        - name: simulator
          image: tpmddn
          imagePullPolicy: IfNotPresent
          args:
            - serve
            - simulator
            - --listen
            - 0.0.0.0:50051
            - --trusted-listen
            - 0.0.0.0:50057
          ports:
            - name: grpc
              containerPort: 50051
            - name: grpc-trusted
              containerPort: 50057
            - name: metrics
              containerPort: 9090
          envFrom:
            - configMapRef:
                name: tpmddn-config
          startupProbe:
            grpc:
              port: 50051
              service: tpmddn.v1.Simulator
            periodSeconds: 2
            failureThreshold: 6
          readinessProbe:
            grpc:
              port: 50051
              service: tpmddn.v1.Simulator
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: 500m
              memory: 512Mi
            limits:
              memory: 2Gi
---
# Ground truth stays in the cluster's trusted callers: the trusted listener (grpc-trusted, 50057)
# admits only the evaluators' pods (orchestrator, leaderboard, arena); the agent listener (grpc, 50051,
# also the kubelet's probes) and metrics admit any source. Needs a CNI that enforces
# NetworkPolicies (Calico, Cilium, ...); without one it is ignored and the trusted port is as
# reachable as the others.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: simulator
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: simulator
  policyTypes:
    - Ingress
  ingress:
    - ports:
        - port: grpc
        - port: metrics
    - from:
        - podSelector:
            matchLabels:
              app.kubernetes.io/name: orchestrator
        - podSelector:
            matchLabels:
              app.kubernetes.io/name: leaderboard
        - podSelector:
            matchLabels:
              app.kubernetes.io/name: arena
      ports:
        - port: grpc-trusted
