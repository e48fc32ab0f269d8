#!/usr/bin/env bash
# One command from a clean clone: build the image, start both profiles on this host (robot
# laptop + workstation, plus the simulated operator), wait until every service is healthy, run
# one mission through the router (`mission` container) and print its outcome, then stop
# everything. Exit status: the mission's.
#   bash deploy/compose-mission.sh            # the mom in the house
#   SOCRATES_PERSON=dad bash deploy/compose-mission.sh
set -euo pipefail
cd "$(dirname "$0")/.."
source deploy/compose-lib.sh
bash deploy/build-image.sh
export COMPOSE_PROJECT_NAME="${COMPOSE_PROJECT_NAME:-socrates}"
compose() { docker-compose --profile robot --profile workstation --profile sim-operator "$@"; }
compose up -d --no-build
trap 'compose logs --no-color --tail 40 > target/compose-mission.log 2>&1 || true; compose down -t 5 >/dev/null 2>&1 || true' EXIT

started=$(date +%s)
wait_healthy router robot search approach console perception operator-sim || exit 3
echo "all services healthy after $(( $(date +%s) - started )) s"
docker-compose --profile mission run --rm mission
