# The SOCRATES system under docker compose. One image (`socrates:latest`, made by
# deploy/build-image.sh from binaries compiled on the host); the command picks the service.
#
# Two machines form one system:
#   robot laptop:   SOCRATES_ROUTER=tcp/router:7447 docker-compose --profile robot up -d
#   workstation:    SOCRATES_ROUTER=tcp/LAPTOP:7447 docker-compose --profile workstation up -d
# (with a GPU: --profile workstation-gpu instead of workstation). On one host, give both
# profiles; `bash deploy/compose-mission.sh` builds the image and runs a mission this way.
# Every service connects to the router only (multicast scouting off, explicit endpoint).

x-service: &service
  image: socrates:latest
  pull_policy: never
  restart: unless-stopped
  init: true
  environment: &environment
    SOCRATES_ZENOH_CONFIG: /opt/socrates/deploy/zenoh/client.json5
    SOCRATES_CONNECT: ${SOCRATES_ROUTER:-tcp/router:7447}
    SOCRATES_ROBOT: ${SOCRATES_ROBOT_NAME:-sim}
    RUST_LOG: ${RUST_LOG:-info}
    # An OTLP/HTTP collector for traces (e.g. http://collector:4318); empty: no export.
    OTEL_EXPORTER_OTLP_ENDPOINT: ${OTEL_EXPORTER_OTLP_ENDPOINT:-}

services:
  # ---------------------------------------------------------------- robot laptop
  router:
    <<: *service
    profiles: [robot, robot-spot]
    command: ["router", "--config", "/opt/socrates/deploy/zenoh/router.json5"]
    environment:
      RUST_LOG: ${RUST_LOG:-info}
    ports: ["7447:7447"]
    healthcheck:
      test: ["CMD", "socrates", "alive", "--any", "--connect", "tcp/127.0.0.1:7447"]
      interval: 5s
      timeout: 4s
      retries: 3

  robot:
    <<: *service
    profiles: [robot]
    command: ["robot", "--map", "maps/${SOCRATES_MAP:-house}"]
    depends_on: [router]
    healthcheck: &alive
      test: ["CMD-SHELL", "socrates alive $${SERVICE}"]
      interval: 5s
      timeout: 4s
      retries: 3
    environment:
      <<: *environment
      SERVICE: robot

  # The same laptop on a Spot instead of the simulator (`--profile robot-spot`; an image built
  # with SOCRATES_FEATURES=spot). The robot's address in SOCRATES_SPOT_HOSTNAME; its CA and a
  # credentials file (username=/password= lines, mode 600) in ./spot/ (docs/robot.md,
  # "Running on a Spot"). Its scans are made from the hand camera's depth.
  robot-spot:
    <<: *service
    profiles: [robot-spot]
    command: ["robot", "--backend", "spot", "--map", "maps/${SOCRATES_MAP:-house}"]
    depends_on: [router]
    # Stop, sit, return the lease and remove the E-stop endpoint before the container goes.
    stop_grace_period: 15s
    healthcheck: *alive
    # The robot's CA (ca.pem) and a credentials file (credentials, mode 600) from this folder.
    volumes: ["${SOCRATES_SPOT_DIR:-./spot}:/run/spot:ro"]
    environment:
      <<: *environment
      SERVICE: robot
      SOCRATES_SPOT_HOSTNAME: ${SOCRATES_SPOT_HOSTNAME:-192.168.80.3}
      SOCRATES_SPOT_CA: /run/spot/ca.pem
      SOCRATES_SPOT_CREDENTIALS: /run/spot/credentials

  search:
    <<: *service
    profiles: [robot, robot-spot]
    command: ["search", "--maps", "/opt/socrates/maps", "--operator-timeout-s", "300"]
    depends_on: [router]
    healthcheck: *alive
    environment:
      <<: *environment
      SERVICE: search
      SOCRATES_LLM_URL: ${SOCRATES_LLM_URL:-}

  approach:
    <<: *service
    profiles: [robot, robot-spot]
    command: ["approach", "serve", "--maps", "/opt/socrates/maps"]
    depends_on: [router]
    healthcheck: *alive
    environment:
      <<: *environment
      SERVICE: approach

  console:
    <<: *service
    profiles: [robot, robot-spot]
    # Reachable from this host only; put a TLS proxy in front to open it wider.
    command: ["console", "--bind", "0.0.0.0:8080", "--maps", "/opt/socrates/maps", "--map", "${SOCRATES_MAP:-house}"]
    ports: ["127.0.0.1:8080:8080"]
    depends_on: [router]
    healthcheck: *alive
    environment:
      <<: *environment
      SERVICE: console
      SOCRATES_CONSOLE_PASSWORD_HASH: ${SOCRATES_CONSOLE_PASSWORD_HASH:-}

  # ---------------------------------------------------------------- workstation
  perception:
    <<: *service
    profiles: [workstation]
    command: ["perception", "--backend", "${SOCRATES_PERCEPTION:-sim}"]
    healthcheck: *alive
    environment:
      <<: *environment
      SERVICE: perception

  perception-gpu:
    <<: *service
    profiles: [workstation-gpu]
    command: ["perception", "--backend", "${SOCRATES_PERCEPTION:-offline}"]
    healthcheck: *alive
    environment:
      <<: *environment
      SERVICE: perception
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: 1
              capabilities: [gpu]

  # ---------------------------------------------------------------- demos and benchmarks
  # Answers "is this the person?" from the simulator's ground truth (never on a real robot).
  operator-sim:
    <<: *service
    profiles: [sim-operator]
    command: ["operator", "--sim", "${SOCRATES_MAP:-house}", "--target", "${SOCRATES_PERSON:-mom}"]
    healthcheck: *alive
    environment:
      <<: *environment
      SERVICE: operator

  # One mission, followed to its end: `docker-compose run --rm mission`.
  mission:
    <<: *service
    profiles: [mission]
    restart: "no"
    command: ["mission", "--map", "maps/${SOCRATES_MAP:-house}", "--person", "${SOCRATES_PERSON:-mom}", "--out", "/tmp/out", "--timeout-s", "600"]

