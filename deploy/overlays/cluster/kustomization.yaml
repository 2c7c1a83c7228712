# A cluster: the slow tempo (mapping, decision: one call per n_waypoint steps, heavy) and the fast
# tempo (planner: every step near the target, light) scale separately, each with its own
# HorizontalPodAutoscaler. Set the image to your registry's:
#   kustomize edit set image tpmddn=registry.example/tpmddn:TAG
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: tpmddn
resources:
  - ../../base
  - hpa-slow-tempo.yaml
  - hpa-fast-tempo.yaml
  - pdb.yaml
images:
  - name: tpmddn
    newName: tpmddn
    newTag: latest
patches:
  - path: slow-tempo.yaml
  - path: fast-tempo.yaml
