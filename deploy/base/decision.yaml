# BreakLLM, LocateLLM, StatusMLLM (slow tempo) over the memory bank. The embedded reasoner's
# model is in the image; TPMDDN_REASONER=openai with TPMDDN_OPENAI_BASE_URL uses an endpoint.
apiVersion: v1
kind: Service
metadata:
  name: decision
  labels:
    app.kubernetes.io/name: decision
  annotations:
    prometheus.io/scrape: "true"
    prometheus.io/port: "9090"
spec:
  selector:
    app.kubernetes.io/name: decision
  ports:
    - name: grpc
      port: 50054
      targetPort: grpc
      appProtocol: grpc
    - name: metrics
      port: 9090
      targetPort: metrics
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: decision
  labels:
    app.kubernetes.io/name: decision
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: decision
  template:
    metadata:
      labels:
        app.kubernetes.io/name: decision
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
      containers:
        - name: decision
          image: tpmddn
          imagePullPolicy: IfNotPresent
          args:
            - serve
            - decision
            - --listen
            - 0.0.0.0:50054
          ports:
            - name: grpc
              containerPort: 50054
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
            - name: OPENAI_API_KEY
              valueFrom:
                secretKeyRef:
                  name: tpmddn-secrets
                  key: OPENAI_API_KEY
                  optional: true
          startupProbe:
            grpc:
              port: 50054
              service: tpmddn.v1.LocateLlm
            periodSeconds: 2
            failureThreshold: 30
          readinessProbe:
            grpc:
              port: 50054
              service: tpmddn.v1.LocateLlm
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 50054
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: 500m
              memory: 768Mi
            limits:
              memory: 2Gi
