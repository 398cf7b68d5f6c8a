#!/usr/bin/env bash
# Stop the cluster that start.sh started in DIR: each daemon by its kept PID, in reverse start order,
# TERM first, KILL after a grace period. Safe to run twice or on a half-started cluster.
#   .ci/slurm/stop.sh DIR [--rm]    # --rm also deletes DIR
set -uo pipefail

dir=${1:?usage: stop.sh DIR [--rm]}
grace=${BUDMAP_SLURM_STOP_GRACE:-15} # seconds per daemon before SIGKILL
[ -d "$dir/pids" ] || exit 0

for pidfile in $(ls -1 "$dir"/pids/*.pid 2>/dev/null | sort -r); do
  pid=$(cat "$pidfile")
  name=$(basename "$pidfile" .pid)
  # Only the daemon we started: a dead daemon's PID may belong to another process by now.
  if [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "${name#*-}" ]; then
    kill -TERM "$pid" 2>/dev/null
    for _ in $(seq $((grace * 10))); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.1
    done
    if kill -0 "$pid" 2>/dev/null; then
      echo "stop.sh: $name (pid $pid) ignored TERM for ${grace}s, killing" >&2
      kill -KILL "$pid" 2>/dev/null
    fi
  fi
  rm -f "$pidfile"
done

# The /etc/slurm/slurm.conf link start.sh made, if it still points into this directory.
if [ -f "$dir/default_conf_link" ]; then
  link=$(cat "$dir/default_conf_link")
  [ -L "$link" ] && [[ "$(readlink "$link")" == "$dir"/* ]] && rm -f "$link"
  rm -f "$dir/default_conf_link"
fi

if [ "${2:-}" = "--rm" ]; then
  rm -rf "$dir"
fi
