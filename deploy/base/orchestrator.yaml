# The dual-tempo episode loop and the episodes API (gRPC on 50055, REST on 8080).
apiVersion: v1
kind: Service
metadata:
  name: orchestrator
  labels:
    app.kubernetes.io/name: orchestrator
  annotations:
    prometheus.io/scrape: "true"
    prometheus.io/port: "9090"
spec:
  selector:
    app.kubernetes.io/name: orchestrator
  ports:
    - name: grpc
      port: 50055
      targetPort: grpc
      appProtocol: grpc
    - name: http
      port: 8080
      targetPort: http
    - name: metrics
      port: 9090
      targetPort: metrics
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: orchestrator
  labels:
    app.kubernetes.io/name: orchestrator
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: orchestrator
  template:
    metadata:
      labels:
        app.kubernetes.io/name: orchestrator
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
      containers:
        - name: orchestrator
          image: tpmddn
          imagePullPolicy: IfNotPresent
          args:
            - serve
            - orchestrator
            - --listen
            - 0.0.0.0:50055
            - --http-listen
            - 0.0.0.0:8080
            - --simulator
            - http://simulator:50057
            - --mapping
            - http://mapping:50052
            - --decision
            - http://decision:50054
            - --planner
            - http://planner:50053
          ports:
            - name: grpc
              containerPort: 50055
            - name: http
              containerPort: 8080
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
              port: 50055
            periodSeconds: 2
            failureThreshold: 6
          readinessProbe:
            grpc:
              port: 50055
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 50055
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: 250m
              memory: 256Mi
            limits:
              memory: 1Gi
