#!/usr/bin/env bash
# The compose fault-injection suite: the real image, the real router, both machines' profiles on
# this host, faults injected with Docker itself (kill, pause, network disconnect, restart) and in
# the perception container's network namespace (tc netem where the kernel has it, else an
# nftables random drop). Each scenario reads Setup -> Fault -> Expected recovery -> Invariant
# and prints what it measured; the first proves the injector works. Exit status 0 only when
# every scenario passed.
#
#   bash deploy/build-image.sh && bash tests/compose/faults.sh
#
# Needs root (or the docker group) and, for the link faults, nsenter and tc or nft on the host.
# Leaves nothing running: the project is taken down on exit. Results also go to
# target/compose-faults/summary.md.
set -euo pipefail
cd "$(dirname "$0")/../.."
source deploy/compose-lib.sh

export COMPOSE_PROJECT_NAME="${COMPOSE_PROJECT_NAME:-socrates-faults}"
out=target/compose-faults
rm -rf "$out"
mkdir -p "$out"
files=(-f compose.yaml -f tests/compose/faults.override.yaml)
compose() { docker-compose "${files[@]}" --profile robot --profile workstation --profile sim-operator "$@"; }
now() { date +%s.%N; }
since() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.2f", b - a }'; }
cid() { compose ps -q "$1"; }
network="${COMPOSE_PROJECT_NAME}_default"
failures=0
summary="$out/summary.md"
echo "| scenario | fault | measured | result |" > "$summary"
echo "|---|---|---|---|" >> "$summary"

report() { # scenario fault measured result
  echo "| $1 | $2 | $3 | $4 |" >> "$summary"
  echo "== $1: $4 ($3)"
  if [ "$4" != pass ]; then failures=$((failures + 1)); fi
}

cleanup() {
  compose logs --no-color --tail 60 > "$out/services.log" 2>&1 || true
  compose down -t 3 >/dev/null 2>&1 || true
}
trap cleanup EXIT

# Is SERVICE's liveliness token visible through the router? (from inside the router container)
alive() { docker exec "$(cid router)" socrates alive "$1" --connect tcp/127.0.0.1:7447 --timeout-s "${2:-1}" >/dev/null 2>&1; }
# Waits up to $2 s until SERVICE is alive (await_alive) or gone (await_gone).
await_alive() { local d=$(( $(date +%s) + $2 )); until alive "$1"; do [ "$(date +%s)" -lt "$d" ] || return 1; sleep 0.2; done; }
await_gone() { local d=$(( $(date +%s) + $2 )); while alive "$1"; do [ "$(date +%s)" -lt "$d" ] || return 1; sleep 0.2; done; }

# Starts a mission in the background from the robot's start pose (the robot is restarted
# first); its log in $out/$1.log, its pid in $mission_pid.
start_mission() {
  docker restart -t 1 "$(cid robot)" >/dev/null
  sleep 1
  await_alive robot 30
  docker-compose "${files[@]}" --profile mission run --rm -T mission > "$out/$1.log" 2>&1 &
  mission_pid=$!
}

# Waits up to $3 s for a line matching $2 in mission log $1.
wait_line() {
  local deadline=$(( $(date +%s) + $3 ))
  until grep -q -- "$2" "$out/$1.log" 2>/dev/null; do
    if [ "$(date +%s)" -gt "$deadline" ]; then return 1; fi
    sleep 0.2
  done
}

# Waits for the mission; sets $r to pass or fail (success, and no false detection).
finish_mission() {
  local rc=0
  wait "$mission_pid" || rc=$?
  if [ "$rc" = 0 ] && grep -q "found the person: .* 0 false detection" "$out/$1.log"; then
    r=pass
  else
    r="fail (exit $rc: $(grep -E "found the person|mission ended|error" "$out/$1.log" | tail -1 || true))"
  fi
}

mission_seconds() { sed -nE 's/.*false detection\(s\), ([0-9.]+) s;.*/\1/p' "$out/$1.log" | tail -1; }

# Runs the perception container's network namespace command from the host.
in_perception_netns() { nsenter -t "$(docker inspect -f '{{.State.Pid}}' "$(cid perception)")" -n "$@"; }

echo "starting both profiles (project $COMPOSE_PROJECT_NAME)"
compose up -d --no-build
wait_healthy router robot search approach console perception operator-sim
echo "all services healthy"

# ---------------------------------------------------------------------------------------------
# 0. The injector works. Setup: perception alive through the router. Fault: disconnect its
# container from the network. Expected: its token disappears (lease), comes back after the
# reconnect. Invariant: the container keeps running.
r=pass
alive perception 3 || r="fail (perception not alive at start)"
t0=$(now)
docker network disconnect "$network" "$(cid perception)"
await_gone perception 30 || r="fail (still alive 30 s after the disconnect)"
lost="$(since "$t0")"
t1=$(now)
docker network connect "$network" "$(cid perception)"
await_alive perception 30 || r="fail (not back 30 s after the reconnect)"
back="$(since "$t1")"
[ "$(docker inspect -f '{{.State.Running}}' "$(cid perception)")" = true ] || r="fail (the container stopped)"
report injector "docker network disconnect perception" "token gone after ${lost} s, back ${back} s after reconnect" "$r"

# ---------------------------------------------------------------------------------------------
# 1. Reference: a mission with no fault (for the time cost of the faults below).
start_mission reference
finish_mission reference
reference_s="$(mission_seconds reference)"
report reference "none" "mission ${reference_s:-?} s" "$r"

# ---------------------------------------------------------------------------------------------
# 2. Perception killed mid-search. Setup: a mission. Fault: docker kill perception once the
# search has its prior; 5 s later docker start. Expected: the search waits on its liveliness
# (perception_down), resumes when it is back. Invariant: nothing perceived while it was down,
# the mission succeeds with no false detection.
start_mission perception-killed
searching=1; wait_line perception-killed "area_selected" 60 || searching=0
docker kill "$(cid perception)" >/dev/null
killed_at_line=$(wc -l < "$out/perception-killed.log")
sleep 5
down_lines="$(tail -n +"$((killed_at_line + 1))" "$out/perception-killed.log")"
t0=$(now)
docker start "$(cid perception)" >/dev/null
back_ok=1; await_alive perception 30 || back_ok=0
back="$(since "$t0")"
finish_mission perception-killed
[ "$searching" = 1 ] || r="fail (no area_selected within 60 s: the fault landed before the search)"
[ "$back_ok" = 1 ] || r="fail (perception not back 30 s after docker start)"
if echo "$down_lines" | grep -qE "person_seen|appearance|operator_answer|found"; then
  r="fail (perceived while perception was down)"
fi
downs="$(grep -c perception_down "$out/perception-killed.log" || true)"
[ "${downs:-0}" -ge 1 ] || r="fail (no perception_down event: the search never noticed)"
report "perception killed" "docker kill perception, docker start after 5 s" \
  "alive ${back} s after start; mission $(mission_seconds perception-killed) s; ${downs} perception_down event(s)" "$r"

# ---------------------------------------------------------------------------------------------
# 3. Laptop <-> workstation partition, then a frozen workstation. Setup: a mission. Faults:
# docker network disconnect perception for 6 s (past nothing: the 10 s lease holds), then
# docker pause perception for 12 s (past the lease). Expected: the search waits and resumes
# both times. Invariant: the mission succeeds, no false detection.
start_mission partition
searching=1; wait_line partition "area_selected" 60 || searching=0
docker network disconnect "$network" "$(cid perception)"
sleep 6
t0=$(now)
docker network connect "$network" "$(cid perception)"
ok=1; await_alive perception 30 || ok=0
healed="$(since "$t0")"
docker pause "$(cid perception)" >/dev/null
sleep 12
t1=$(now)
docker unpause "$(cid perception)" >/dev/null
await_alive perception 30 || ok=0
thawed="$(since "$t1")"
finish_mission partition
[ "$searching" = 1 ] || r="fail (no area_selected within 60 s: the fault landed before the search)"
[ "$ok" = 1 ] || r="fail (perception not back after the heal: ${healed} s / ${thawed} s)"
report "workstation partition + pause" "network disconnect 6 s, then docker pause 12 s" \
  "alive ${healed} s after reconnect, ${thawed} s after unpause; mission $(mission_seconds partition) s" "$r"

# ---------------------------------------------------------------------------------------------
# 4. Router restart. Setup: a mission. Fault: docker restart router. Expected: every service
# reconnects (the client configs retry forever). Invariant: the mission goes on and succeeds.
start_mission router-restart
searching=1; wait_line router-restart "area_selected" 60 || searching=0
t0=$(now)
docker restart -t 1 "$(cid router)" >/dev/null
ok=1
for s in robot perception search approach operator; do
  await_alive "$s" 60 || ok=0
done
back="$(since "$t0")"
finish_mission router-restart
[ "$searching" = 1 ] || r="fail (no area_selected within 60 s: the fault landed before the search)"
[ "$ok" = 1 ] || r="fail (not every service back within 60 s)"
report "router restart" "docker restart router" "every service back ${back} s after the restart began; mission $(mission_seconds router-restart) s" "$r"

# ---------------------------------------------------------------------------------------------
# 5. A slow, lossy workstation link. Setup: a mission. Fault: 150 +- 50 ms delay and 5 % loss on
# the perception container's interface (tc netem); where the kernel has no netem, 5 % loss by
# an nftables random drop in that namespace (the delay is then covered by the fast suite's
# link in tests/faults.rs). Expected and invariant: the mission succeeds; report the time cost.
fault=""
if in_perception_netns tc qdisc add dev eth0 root netem delay 150ms 50ms loss 5% 2>/dev/null; then
  fault="tc netem delay 150ms 50ms loss 5%"
  undo() { in_perception_netns tc qdisc del dev eth0 root 2>/dev/null || true; }
elif in_perception_netns nft add table inet socrates_chaos 2>/dev/null; then
  in_perception_netns nft add chain inet socrates_chaos out '{ type filter hook output priority 0; policy accept; }'
  in_perception_netns nft add chain inet socrates_chaos in '{ type filter hook input priority 0; policy accept; }'
  in_perception_netns nft add rule inet socrates_chaos out numgen random mod 100 lt 5 drop
  in_perception_netns nft add rule inet socrates_chaos in numgen random mod 100 lt 5 drop
  fault="5 % loss each way (nftables; no netem in this kernel: no delay)"
  undo() { in_perception_netns nft delete table inet socrates_chaos 2>/dev/null || true; }
fi
if [ -n "$fault" ]; then
  start_mission lossy
  finish_mission lossy
  undo
  lossy_s="$(mission_seconds lossy)"
  report "slow, lossy link" "$fault" "mission ${lossy_s:-?} s vs ${reference_s:-?} s without" "$r"
else
  report "slow, lossy link" "none available (no tc netem, no nft, or no nsenter)" "-" "fail"
fi

echo
cat "$summary"
if [ "$failures" -gt 0 ]; then
  echo "$failures scenario(s) failed; logs in $out" >&2
  exit 1
fi
echo "every compose fault scenario passed"
