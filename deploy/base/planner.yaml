# The motion planner and the fast-tempo policy: stateless; scale it on its own.
apiVersion: v1
kind: Service
metadata:
  name: planner
  labels:
    app.kubernetes.io/name: planner
  annotations:
    prometheus.io/scrape: "true"
    prometheus.io/port: "9090"
spec:
  selector:
    app.kubernetes.io/name: planner
  ports:
    - name: grpc
      port: 50053
      targetPort: grpc
      appProtocol: grpc
    - name: metrics
      port: 9090
      targetPort: metrics
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: planner
  labels:
    app.kubernetes.io/name: planner
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: planner
  template:
    metadata:
      labels:
        app.kubernetes.io/name: planner
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
      containers:
        - name: planner
          image: tpmddn
          imagePullPolicy: IfNotPresent
          args:
            - serve
            - planner
            - --listen
            - 0.0.0.0:50053
          ports:
            - name: grpc
              containerPort: 50053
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
              port: 50053
              service: tpmddn.v1.Planner
            periodSeconds: 2
            failureThreshold: 6
          readinessProbe:
            grpc:
              port: 50053
              service: tpmddn.v1.Planner
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 50053
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: 250m
              memory: 256Mi
            limits:
              memory: 1Gi
