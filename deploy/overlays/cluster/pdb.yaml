# Keep at least one replica of each scaled service through node drains.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: mapping
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: mapping
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: decision
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: decision
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: planner
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: planner
