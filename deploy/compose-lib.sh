# Sourced by deploy/compose-mission.sh and tests/compose/faults.sh; the caller defines
# `compose` (docker-compose with its files and profiles).

# Waits until every SERVICE's container reports healthy, 120 s in all; on failure prints the
# laggard's last log lines and returns 3 (the network failure class).
wait_healthy() {
  local started service id status
  started=$(date +%s)
  for service in "$@"; do
    while true; do
      id="$(compose ps -q "$service")"
      status="$(docker inspect -f '{{.State.Health.Status}}' "$id" 2>/dev/null || echo missing)"
      [ "$status" = healthy ] && break
      if [ $(( $(date +%s) - started )) -gt 120 ]; then
        echo "$service is not healthy after 120 s ($status)" >&2
        compose logs --tail 20 "$service" >&2
        return 3
      fi
      sleep 1
    done
  done
}
