# AWMSystem as one container per service against one Postgres memory bank.
#
#   docker compose up --build          # the episodes API on http://127.0.0.1:8080 (gRPC :50055),
#                                      # the leaderboard on http://127.0.0.1:8081 (gRPC :50056),
#                                      # the Arena on 127.0.0.1:50058 (gRPC; participants:
#                                      # docker compose exec arena tpmddn participants add NAME)
#
# Every service runs the same image (Dockerfile: `tpmddn` + the embedded reasoner's model) as
# `tpmddn serve <service>`; settings are TPMDDN_* environment variables (`tpmddn serve <service>
# --help` lists them). Healthchecks ask each server's gRPC health service (`tpmddn health`).
# Optional variables: POSTGRES_PASSWORD, TPMDDN_TAG, TPMDDN_REASONER (embedded | openai),
# TPMDDN_OPENAI_BASE_URL, TPMDDN_OPENAI_MODEL, OPENAI_API_KEY.
# crates/cli/tests/cli/deploy_files.rs checks this file offline and runs each service's command.

x-tpmddn-build: &tpmddn-build
  context: .
  dockerfile: Dockerfile

services:
  postgres:
    image: postgres:17
    environment:
      POSTGRES_USER: tpmddn
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-tpmddn}
      POSTGRES_DB: tpmddn
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U tpmddn -d tpmddn"]
      interval: 5s
      timeout: 5s
      retries: 20
    restart: unless-stopped

  simulator:
    build: *tpmddn-build
    image: tpmddn:${TPMDDN_TAG:-latest}
    # 50051 serves agents (no ground truth); 50057, the trusted listener, serves the evaluator
    # (orchestrator, leaderboard) GetSceneInfo and GeodesicDistance too. Neither is published.
    command: ["serve", "simulator", "--listen", "0.0.0.0:50051", "--trusted-listen", "0.0.0.0:50057"]
    environment:
      TPMDDN_LOG: info
      TPMDDN_MAX_SESSIONS: "1024"
      TPMDDN_MAX_SESSIONS_PER_CALLER: "64"
      TPMDDN_SESSION_IDLE_TIMEOUT: 10m
      TPMDDN_METRICS_LISTEN: 0.0.0.0:9090
    healthcheck:
      test: ["CMD", "tpmddn", "health", "--addr", "127.0.0.1:50051", "--service", "tpmddn.v1.Simulator"]
      interval: 5s
      timeout: 5s
      retries: 12
      start_period: 5s
    restart: unless-stopped

  mapping:
    build: *tpmddn-build
    image: tpmddn:${TPMDDN_TAG:-latest}
    command: ["serve", "mapping", "--listen", "0.0.0.0:50052"]
    environment:
      TPMDDN_LOG: info
      TPMDDN_DATABASE_URL: postgres://tpmddn:${POSTGRES_PASSWORD:-tpmddn}@postgres:5432/tpmddn
      TPMDDN_DETECTOR: gt
      TPMDDN_NOISE_SEED: "0"
      TPMDDN_METRICS_LISTEN: 0.0.0.0:9090
    depends_on:
      postgres:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "tpmddn", "health", "--addr", "127.0.0.1:50052", "--service", "tpmddn.v1.Mapping"]
      interval: 5s
      timeout: 5s
      retries: 12
      start_period: 5s
    restart: unless-stopped

  planner:
    build: *tpmddn-build
    image: tpmddn:${TPMDDN_TAG:-latest}
    command: ["serve", "planner", "--listen", "0.0.0.0:50053"]
    environment:
      TPMDDN_LOG: info
      TPMDDN_METRICS_LISTEN: 0.0.0.0:9090
    healthcheck:
      test: ["CMD", "tpmddn", "health", "--addr", "127.0.0.1:50053", "--service", "tpmddn.v1.Planner"]
      interval: 5s
      timeout: 5s
      retries: 12
      start_period: 5s
    restart: unless-stopped

  decision:
    build: *tpmddn-build
    image: tpmddn:${TPMDDN_TAG:-latest}
    command: ["serve", "decision", "--listen", "0.0.0.0:50054"]
    environment:
      TPMDDN_LOG: info
      TPMDDN_DATABASE_URL: postgres://tpmddn:${POSTGRES_PASSWORD:-tpmddn}@postgres:5432/tpmddn
      TPMDDN_REASONER: ${TPMDDN_REASONER:-embedded}
      TPMDDN_OPENAI_BASE_URL: ${TPMDDN_OPENAI_BASE_URL:-}
      TPMDDN_OPENAI_MODEL: ${TPMDDN_OPENAI_MODEL:-gpt-4o}
      OPENAI_API_KEY: ${OPENAI_API_KEY:-}
      TPMDDN_METRICS_LISTEN: 0.0.0.0:9090
    depends_on:
      postgres:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "tpmddn", "health", "--addr", "127.0.0.1:50054", "--service", "tpmddn.v1.LocateLlm"]
      interval: 5s
      timeout: 5s
      retries: 12
      start_period: 20s
    restart: unless-stopped

  orchestrator:
    build: *tpmddn-build
    image: tpmddn:${TPMDDN_TAG:-latest}
    command:
      - serve
      - orchestrator
      - --listen
      - 0.0.0.0:50055
      - --http-listen
      - 0.0.0.0:8080
      - --simulator
      - http://simulator:50057
      - --mapping
      - http://mapping:50052
      - --decision
      - http://decision:50054
      - --planner
      - http://planner:50053
    environment:
      TPMDDN_LOG: info
      TPMDDN_DATABASE_URL: postgres://tpmddn:${POSTGRES_PASSWORD:-tpmddn}@postgres:5432/tpmddn
      TPMDDN_METRICS_LISTEN: 0.0.0.0:9090
    ports:
      - "8080:8080"
      - "50055:50055"
    depends_on:
      postgres:
        condition: service_healthy
      simulator:
        condition: service_healthy
      mapping:
        condition: service_healthy
      planner:
        condition: service_healthy
      decision:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "tpmddn", "health", "--addr", "127.0.0.1:50055"]
      interval: 5s
      timeout: 5s
      retries: 12
      start_period: 5s
    restart: unless-stopped

  leaderboard:
    build: *tpmddn-build
    image: tpmddn:${TPMDDN_TAG:-latest}
    command:
      - serve
      - leaderboard
      - --listen
      - 0.0.0.0:50056
      - --http-listen
      - 0.0.0.0:8081
      - --simulator
      - http://simulator:50057
    environment:
      TPMDDN_LOG: info
      TPMDDN_DATABASE_URL: postgres://tpmddn:${POSTGRES_PASSWORD:-tpmddn}@postgres:5432/tpmddn
      TPMDDN_METRICS_LISTEN: 0.0.0.0:9090
    ports:
      - "8081:8081"
      - "50056:50056"
    depends_on:
      postgres:
        condition: service_healthy
      simulator:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "tpmddn", "health", "--addr", "127.0.0.1:50056", "--service", "tpmddn.v1.Leaderboard"]
      interval: 5s
      timeout: 5s
      retries: 12
      start_period: 5s
    restart: unless-stopped

  arena:
    build: *tpmddn-build
    image: tpmddn:${TPMDDN_TAG:-latest}
    # Outside agents play the dataset's splits here over one gRPC stream each, seeing only their
    # sensors; episodes run in the simulator's trusted listener and are scored there.
    command:
      - serve
      - arena
      - --listen
      - 0.0.0.0:50058
      - --simulator
      - http://simulator:50057
    environment:
      TPMDDN_LOG: info
      TPMDDN_DATABASE_URL: postgres://tpmddn:${POSTGRES_PASSWORD:-tpmddn}@postgres:5432/tpmddn
      TPMDDN_METRICS_LISTEN: 0.0.0.0:9090
    ports:
      - "50058:50058"
    depends_on:
      postgres:
        condition: service_healthy
      simulator:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "tpmddn", "health", "--addr", "127.0.0.1:50058", "--service", "tpmddn.v1.Arena"]
      interval: 5s
      timeout: 5s
      retries: 12
      start_period: 5s
    restart: unless-stopped

volumes:
  pgdata:
