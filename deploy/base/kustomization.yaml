# AWMSystem on Kubernetes: one Deployment + Service per service, a Postgres StatefulSet as the
# memory bank, settings in a ConfigMap, credentials in a Secret. `kubectl apply -k deploy/base`
# for one replica of each; deploy/overlays/cluster scales slow and fast tempo separately.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: tpmddn
labels:
  - pairs:
      app.kubernetes.io/part-of: tpmddn
resources:
  - namespace.yaml
  - configmap.yaml
  - secret.yaml
  - postgres.yaml
  - simulator.yaml
  - mapping.yaml
  - planner.yaml
  - decision.yaml
  - orchestrator.yaml
  - leaderboard.yaml
  - arena.yaml
images:
  - name: tpmddn
    newTag: latest
