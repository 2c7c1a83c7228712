# Fast tempo: many small planner replicas (A*, the specialist policy), scaled by
# hpa-fast-tempo.yaml.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: planner
spec:
  replicas: 3
  template:
    spec:
      containers:
        - name: planner
          resources:
            requests:
              cpu: 250m
              memory: 256Mi
            limits:
              memory: 1Gi
