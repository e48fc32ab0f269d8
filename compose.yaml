# Minimal distributed set-up: a Zenoh router and the simulated robot as separate containers.
# Build the binary first (`cargo build --release -p socrates`), then `docker compose up --build`;
# the image starts FROM debian:bookworm-slim, which must be pullable or present locally.
# The deployment issue adds perception, search, approach, console, profiles and TLS.
services:
  router:
    image: socrates:latest
    build: { context: ., dockerfile: deploy/Dockerfile }
    pull_policy: never
    command: ["router", "--config", "/opt/socrates/deploy/zenoh/router.json5"]
    ports: ["7447:7447"]
    restart: unless-stopped

  robot:
    image: socrates:latest
    pull_policy: never
    command: ["robot", "--map", "house"]
    environment:
      SOCRATES_ZENOH_CONFIG: /opt/socrates/deploy/zenoh/client.json5
      SOCRATES_CONNECT: tcp/router:7447
      SOCRATES_ROBOT: sim
    depends_on: [router]
    restart: unless-stopped
