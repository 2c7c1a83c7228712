# Slow tempo: mapping and decision start at two replicas with more CPU each (point clouds,
# embeddings); their HPAs (hpa-slow-tempo.yaml) take it from there.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: mapping
spec:
  replicas: 2
  template:
    spec:
      containers:
        - name: mapping
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              memory: 4Gi
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: decision
spec:
  replicas: 2
  template:
    spec:
      containers:
        - name: decision
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              memory: 4Gi
