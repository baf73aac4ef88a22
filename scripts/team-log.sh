#!/usr/bin/env bash
# Record a team's LCM traffic, and replay one robot's sensors from a recording into a daemon.
#
#   scripts/team-log.sh record LOG [--lcm-url URL]
#       lcm-logger of every channel (robots' tiles, digests, poses, status; the world server's
#       scans, odometry, clock and truth) into LOG until Ctrl-C / SIGTERM.
#
#   scripts/team-log.sh replay LOG CONFIG --robot-id N [--speed S] [--lcm-url URL] [--here]
#                      [--build-dir DIR] [-- DELTAMAPD_OPTIONS...]
#       Starts deltamapd CONFIG (robot N, plus any options after --) and plays into it, with
#       lcm-logplayer, what robot N's HAL heard: SIM_CLOCK, SIM_R<N>_SCAN and SIM_R<N>_ODOM (and
#       SIM_R<N>_TRUTH, which only monitors read). The daemon tracks, maps and dispatches as it
#       did live (its motor commands go nowhere: the replay is open loop). When the log ends,
#       the daemon is stopped with SIGTERM and writes its map and time-map. Unless --here, the
#       replay runs in a private network namespace (when the machine allows it), so it cannot
#       disturb a live team on the same host.
#
# Default URL: LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0.
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
url=${LCM_DEFAULT_URL:-udpm://239.255.76.67:7667?ttl=0}

die() {
  echo "team-log: $*" >&2
  exit 2
}
usage() {
  sed -n '2,21p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'
  exit "${1:-0}"
}

[ $# -ge 1 ] || usage 2
command=$1
shift
case "$command" in
  -h | --help) usage 0 ;;
  record)
    [ $# -ge 1 ] || die "record needs LOG"
    log=$1
    shift
    while [ $# -gt 0 ]; do
      case "$1" in
        --lcm-url) url=${2:?--lcm-url needs a URL}; shift 2 ;;
        *) die "record: unknown option '$1'" ;;
      esac
    done
    command -v lcm-logger >/dev/null || die "lcm-logger is not installed (liblcm-bin)"
    echo "team-log: recording $url into $log (Ctrl-C to stop)" >&2
    exec lcm-logger --quiet --force --lcm-url="$url" "$log"
    ;;
  replay)
    [ $# -ge 2 ] || die "replay needs LOG and CONFIG"
    log=$1
    config=$2
    shift 2
    robot_id="" speed=1 here=0 build="$repo/build"
    daemon_args=()
    while [ $# -gt 0 ]; do
      case "$1" in
        --robot-id) robot_id=${2:?--robot-id needs N}; shift 2 ;;
        --speed) speed=${2:?--speed needs a factor}; shift 2 ;;
        --lcm-url) url=${2:?--lcm-url needs a URL}; shift 2 ;;
        --here) here=1; shift ;;
        --build-dir) build=${2:?--build-dir needs a folder}; shift 2 ;;
        --) shift; daemon_args=("$@"); break ;;
        *) die "replay: unknown option '$1'" ;;
      esac
    done
    [ -n "$robot_id" ] || die "replay needs --robot-id N (whose sensors to play)"
    [ -f "$log" ] || die "no log file $log"
    command -v lcm-logplayer >/dev/null || die "lcm-logplayer is not installed (liblcm-bin)"
    daemon="$build/bin/deltamapd"
    [ -x "$daemon" ] || die "$daemon is missing (make build)"
    if [ "$here" = 0 ] && [ -z "${TEAM_LOG_INSIDE_NETNS:-}" ]; then
      flag=-n
      [ "$(id -u)" = 0 ] || flag=-rn
      if unshare "$flag" true 2>/dev/null; then
        exec env TEAM_LOG_INSIDE_NETNS=1 unshare "$flag" bash -c \
          'ip link set lo up multicast on && ip route add 224.0.0.0/4 dev lo && exec "$0" "$@"' \
          "${BASH_SOURCE[0]}" replay "$log" "$config" --robot-id "$robot_id" --speed "$speed" \
          --lcm-url "$url" --build-dir "$build" -- "${daemon_args[@]}"
      fi
      echo "team-log: no private network namespace here; replaying on this host ($url)" >&2
    fi
    daemon_log=$(mktemp)
    "$daemon" "$config" --robot-id "$robot_id" --lcm-url "$url" "${daemon_args[@]}" \
      >"$daemon_log" 2>&1 &
    pid=$!
    trap 'kill -TERM $pid 2>/dev/null || true; rm -f "$daemon_log"' EXIT
    for _ in $(seq 300); do
      grep -q "running:" "$daemon_log" && break
      kill -0 $pid 2>/dev/null || { cat "$daemon_log" >&2; die "deltamapd exited at start-up"; }
      sleep 0.1
    done
    echo "team-log: replaying robot $robot_id's sensors from $log at ${speed}x into deltamapd (pid $pid)" >&2
    lcm-logplayer --lcm-url="$url" --speed="$speed" \
      --regexp="^(SIM_CLOCK|SIM_R${robot_id}_(SCAN|ODOM|TRUTH))\$" "$log"
    echo "team-log: log played; stopping deltamapd" >&2
    kill -TERM $pid
    status=0
    wait $pid || status=$?
    cat "$daemon_log"
    exit $status
    ;;
  *) usage 2 ;;
esac
