# Settings shared by every service (each flag of `tpmddn serve <service>` has a TPMDDN_*
# variable; `--help` lists them). Credentials live in the Secret tpmddn-secrets.
apiVersion: v1
kind: ConfigMap
metadata:
  name: tpmddn-config
data:
  TPMDDN_LOG: info
  TPMDDN_METRICS_LISTEN: 0.0.0.0:9090
  TPMDDN_MAX_SESSIONS: "1024"
  TPMDDN_MAX_SESSIONS_PER_CALLER: "64"
  TPMDDN_SESSION_IDLE_TIMEOUT: 10m
  TPMDDN_DETECTOR: gt
  TPMDDN_NOISE_SEED: "0"
  TPMDDN_REASONER: embedded
  TPMDDN_OPENAI_MODEL: gpt-4o
