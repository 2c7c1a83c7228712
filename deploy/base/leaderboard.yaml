# The leaderboard: submissions scored by replaying them in the simulator (gRPC on 50056, REST and
# the ranked web page on 8081). Submissions live in Postgres; unfinished ones are scored again
# after a restart. One replica: it scores one submission at a time.
apiVersion: v1
kind: Service
metadata:
  name: leaderboard
  labels:
    app.kubernetes.io/name: leaderboard
  annotations:
    prometheus.io/scrape: "true"
    prometheus.io/port: "9090"
spec:
  selector:
    app.kubernetes.io/name: leaderboard
  ports:
    - name: grpc
      port: 50056
      targetPort: grpc
      appProtocol: grpc
    - name: http
      port: 8081
      targetPort: http
    - name: metrics
      port: 9090
      targetPort: metrics
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: leaderboard
  labels:
    app.kubernetes.io/name: leaderboard
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: leaderboard
  template:
    metadata:
      labels:
        app.kubernetes.io/name: leaderboard
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
      containers:
        - name: leaderboard
          image: tpmddn
          imagePullPolicy: IfNotPresent
          args:
            - serve
            - leaderboard
            - --listen
            - 0.0.0.0:50056
            - --http-listen
            - 0.0.0.0:8081
            - --simulator
            - http://simulator:50057
          ports:
            - name: grpc
              containerPort: 50056
            - name: http
              containerPort: 8081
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
              port: 50056
              service: tpmddn.v1.Leaderboard
            periodSeconds: 2
            failureThreshold: 15
          readinessProbe:
            grpc:
              port: 50056
              service: tpmddn.v1.Leaderboard
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 50056
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: 250m
              memory: 256Mi
            limits:
              memory: 1Gi
