# Placeholder credentials for a first try: replace them before any real use, e.g.
#   kubectl -n tpmddn create secret generic tpmddn-secrets \
#     --from-literal=POSTGRES_PASSWORD=... \
#     --from-literal=TPMDDN_DATABASE_URL=postgres://tpmddn:...@postgres:5432/tpmddn \
#     --from-literal=OPENAI_API_KEY=... --dry-run=client -o yaml > secret.yaml
# or point TPMDDN_DATABASE_URL at an external Postgres (and drop postgres.yaml). See
# docs/deploy.md.
apiVersion: v1
kind: Secret
metadata:
  name: tpmddn-secrets
type: Opaque
stringData:
  POSTGRES_PASSWORD: change-me
  TPMDDN_DATABASE_URL: postgres://tpmddn:change-me@postgres:5432/tpmddn
  OPENAI_API_KEY: ""
