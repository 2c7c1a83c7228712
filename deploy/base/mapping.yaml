# MASMap (slow tempo): stateless over the memory bank; scale it with decision.
apiVersion: v1
kind: Service
metadata:
  name: mapping
  labels:
    app.kubernetes.io/name: mapping
  annotations:
    prometheus.io/scrape: "true"
    prometheus.io/port: "9090"
spec:
  selector:
    app.kubernetes.io/name: mapping
  ports:
    - name: grpc
      port: 50052
      targetPort: grpc
      appProtocol: grpc
    - name: metrics
      port: 9090
      targetPort: metrics
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: mapping
  labels:
    app.kubernetes.io/name: mapping
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: mapping
  template:
    metadata:
      labels:
        app.kubernetes.io/name: mapping
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
      containers:
        - name: mapping
          image: tpmddn
          imagePullPolicy: IfNotPresent
          args:
            - serve
            - mapping
            - --listen
            - 0.0.0.0:50052
          ports:
            - name: grpc
              containerPort: 50052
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
              port: 50052
              service: tpmddn.v1.Mapping
            periodSeconds: 2
            failureThreshold: 6
          readinessProbe:
            grpc:
              port: 50052
              service: tpmddn.v1.Mapping
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 50052
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: 500m
              memory: 512Mi
            limits:
              memory: 2Gi
