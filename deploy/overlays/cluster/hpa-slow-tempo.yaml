# Slow tempo autoscaling: mapping and decision on CPU, scaling down slowly (episodes are long).
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: mapping
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: mapping
  minReplicas: 2
  maxReplicas: 8
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: decision
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: decision
  minReplicas: 2
  maxReplicas: 8
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
