#!/usr/bin/env bash
# Install a single-node SLURM (slurmctld + slurmd + slurmdbd on MariaDB, munge auth) from Debian.
# Idempotent and quiet: does nothing when the binaries are already there. Needs root and apt.
set -euo pipefail

need=(slurmctld slurmd slurmdbd sacctmgr munged mariadbd)
missing=0
for bin in "${need[@]}"; do
  command -v "$bin" >/dev/null 2>&1 || [ -x "/usr/sbin/$bin" ] || missing=1
done
[ "$missing" = 0 ] && exit 0

if [ "$(id -u)" != 0 ]; then
  echo "install.sh: needs root to apt-get install slurm-wlm munge slurmdbd mariadb-server" >&2
  exit 1
fi

export DEBIAN_FRONTEND=noninteractive
log=$(mktemp -t slurm-install.XXXXXX.log)
# policy-rc.d = 101 stops the packages' postinst from starting their services: start.sh runs them
# in the foreground under a temporary directory instead.
policy=/usr/sbin/policy-rc.d
had_policy=0
[ -e "$policy" ] && had_policy=1
if [ "$had_policy" = 0 ]; then
  printf '#!/bin/sh\nexit 101\n' >"$policy"
  chmod +x "$policy"
fi
restore() { if [ "$had_policy" = 0 ]; then rm -f "$policy"; fi; }
trap restore EXIT

if ! { timeout -k 10 120 apt-get update -qq &&
  timeout -k 10 600 apt-get install -y -qq --no-install-recommends \
    slurm-wlm munge slurmdbd mariadb-server; } >"$log" 2>&1; then
  echo "install.sh: apt-get failed; last lines of $log:" >&2
  tail -n 30 "$log" >&2
  exit 1
fi
rm -f "$log"
