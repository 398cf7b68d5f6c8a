#!/usr/bin/env bash
# Start a throw-away single-node SLURM cluster (munged, MariaDB, slurmdbd, slurmctld, slurmd) with
# every config, state, socket and log file under one directory. Needs root; run install.sh first.
#
#   env_file=$(.ci/slurm/start.sh [DIR])   # DIR defaults to a fresh mktemp directory
#   . "$env_file"                          # SLURM_CONF, BUDMAP_SLURM_ACCOUNT/PARTITION/DIR
#   .ci/slurm/stop.sh "$BUDMAP_SLURM_DIR"  # stops the daemons in reverse order by PID
#
# Each daemon runs in its foreground mode (its PID kept in DIR/pids/), and the next one starts only
# once the previous one answers. On any failure the logs are printed, everything started is
# stopped and the script exits non-zero. The only stdout line is the env file's path.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
ready_timeout=${BUDMAP_SLURM_READY_TIMEOUT:-60} # seconds per daemon
account=budmap
partition=debug
cluster=budmap

if [ "$(id -u)" != 0 ]; then
  echo "start.sh: must run as root (slurmd runs jobs as their submitting user)" >&2
  exit 1
fi

# Under /tmp whatever TMPDIR says: the munge user must be able to reach its key and socket.
dir=${1:-$(mktemp -d /tmp/budmap-slurm.XXXXXX)}
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
# Other users (munge, the mysql client) must traverse it; the key and DB password stay private below.
chmod 755 "$dir"
mkdir -p "$dir"/{etc,pids,log,run,state,spool,mysql,munge}
log() { echo "start.sh: $*" >&2; }

fail() {
  log "FAILED: $*"
  for f in "$dir"/log/*.log; do
    [ -s "$f" ] || continue
    echo "----- $f (last 25 lines) -----" >&2
    tail -n 25 "$f" >&2
  done
  "$here/stop.sh" "$dir" >&2 || true
  exit 1
}
trap 'fail "interrupted or unexpected error (line $LINENO)"' ERR INT TERM

# Start "$@" in the background as daemon NN-name, with no link to our stdout (so $(start.sh) returns).
launch() {
  local name=$1
  shift
  "$@" </dev/null >>"$dir/log/$name.log" 2>&1 &
  echo $! >"$dir/pids/$name.pid"
}

# Wait until the check command succeeds; fail early if the daemon died.
wait_ready() {
  local name=$1
  shift
  local pid deadline=$((SECONDS + ready_timeout))
  pid=$(cat "$dir/pids/$name.pid")
  until timeout -k 2 10 "$@" >/dev/null 2>&1; do
    kill -0 "$pid" 2>/dev/null || fail "$name (pid $pid) exited during start-up"
    [ "$SECONDS" -lt "$deadline" ] || fail "$name not ready after ${ready_timeout}s"
    sleep 0.5
  done
  log "$name ready (pid $pid, ${SECONDS}s)"
}

# The one path outside $dir: the snakemake jobstep plugin drops every SLURM_* variable (SLURM_CONF
# too) before its `srun` inside a job, so srun must find the config at the compiled-in default path.
# A real cluster has that file; here it is a link, made only where there is none (or a dangling one
# from an earlier run), and removed by stop.sh.
default_conf=/etc/slurm/slurm.conf
if [ -L "$default_conf" ] && [ ! -e "$default_conf" ]; then
  rm -f "$default_conf"
fi
if [ -e "$default_conf" ] || [ -L "$default_conf" ]; then
  fail "$default_conf exists (-> $(readlink -f "$default_conf")): another SLURM is configured here; stop it first"
fi
mkdir -p "$(dirname "$default_conf")"
ln -s "$dir/etc/slurm.conf" "$default_conf"
echo "$default_conf" >"$dir/default_conf_link"

# --- munge: its own key and socket ---------------------------------------------------------------
munge_sock=$dir/munge/munge.socket
if [ ! -s "$dir/munge/munge.key" ]; then
  mungekey --create --keyfile="$dir/munge/munge.key" --bits=1024 >/dev/null 2>&1 ||
    dd if=/dev/urandom of="$dir/munge/munge.key" bs=128 count=1 status=none
fi
chown -R munge:munge "$dir/munge"
chmod 600 "$dir/munge/munge.key"
chmod 711 "$dir/munge" # clients reach the socket; the key file itself stays 600
launch 10-munged setpriv --reuid=munge --regid=munge --init-groups \
  munged --foreground --force --socket="$munge_sock" --key-file="$dir/munge/munge.key" \
  --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge/munged.log" \
  --seed-file="$dir/munge/munged.seed"
wait_ready 10-munged bash -c "munge -n -S '$munge_sock' | unmunge -S '$munge_sock'"

# --- MariaDB on a unix socket only -------------------------------------------------------------------
db_sock=$dir/run/mysqld.sock
db_pass=$(od -An -N12 -tx1 /dev/urandom | tr -d ' \n')
if [ ! -d "$dir/mysql/mysql" ]; then
  timeout -k 5 120 mariadb-install-db --no-defaults --user=root --datadir="$dir/mysql" \
    --auth-root-authentication-method=socket --skip-test-db >"$dir/log/mariadb-install.log" 2>&1 ||
    fail "mariadb-install-db"
fi
launch 20-mariadbd mariadbd --no-defaults --user=root --datadir="$dir/mysql" --socket="$db_sock" \
  --pid-file="$dir/run/mariadbd.pid" --skip-networking --skip-log-bin \
  --innodb-buffer-pool-size=64M --innodb-log-file-size=16M
wait_ready 20-mariadbd mariadb-admin --no-defaults --socket="$db_sock" -u root ping
mariadb --no-defaults --socket="$db_sock" -u root <<SQL || fail "creating the slurm database user"
CREATE USER IF NOT EXISTS 'slurm'@'localhost';
ALTER USER 'slurm'@'localhost' IDENTIFIED BY '$db_pass';
GRANT ALL ON slurm_acct_db.* TO 'slurm'@'localhost';
SQL

# --- SLURM configs -----------------------------------------------------------------------------
cpus=$(nproc)
# What slurmd detects is the most it will accept; configure exactly that.
real_mem=$(slurmd -C | sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p')
[ -n "$real_mem" ] || fail "could not read RealMemory from slurmd -C"

cat >"$dir/etc/slurm.conf" <<EOF
ClusterName=$cluster
SlurmctldHost=localhost(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$munge_sock
CredType=cred/munge
SlurmctldPort=6817
SlurmdPort=6818
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/run/slurmctld.pid
SlurmdPidFile=$dir/run/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
SchedulerType=sched/backfill
AccountingStorageType=accounting_storage/slurmdbd
AccountingStorageHost=localhost
AccountingStoragePort=6819
# For slurmdbd connections SLURM takes the munge socket from here, not from AuthInfo.
AccountingStoragePass=$munge_sock
# The executor plugin puts the rule name in --comment; keep it for sacct (the test reads it).
AccountingStoreFlags=job_comment
JobAcctGatherType=jobacct_gather/linux
JobAcctGatherFrequency=10
JobCompType=jobcomp/none
ReturnToService=2
InactiveLimit=0
KillWait=5
Waittime=0
MinJobAge=300
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$real_mem State=UNKNOWN
PartitionName=$partition Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF

cat >"$dir/etc/slurmdbd.conf" <<EOF
AuthType=auth/munge
AuthInfo=socket=$munge_sock
DbdHost=localhost
DbdAddr=127.0.0.1
DbdPort=6819
SlurmUser=root
LogFile=$dir/log/slurmdbd.log
PidFile=$dir/run/slurmdbd.pid
StorageType=accounting_storage/mysql
StorageHost=localhost
StorageUser=slurm
StoragePass=$db_pass
StorageLoc=slurm_acct_db
EOF
chmod 600 "$dir/etc/slurmdbd.conf"

export SLURM_CONF=$dir/etc/slurm.conf # slurmdbd finds slurmdbd.conf beside it
cat >"$dir/env" <<EOF
export SLURM_CONF=$SLURM_CONF
export BUDMAP_SLURM_DIR=$dir
export BUDMAP_SLURM_ACCOUNT=$account
export BUDMAP_SLURM_PARTITION=$partition
EOF

# --- slurmdbd, slurmctld, slurmd -----------------------------------------------------------------
# "localhost" in StorageHost means the unix socket; libmariadb takes its path from MYSQL_UNIX_PORT.
launch 30-slurmdbd env MYSQL_UNIX_PORT="$db_sock" slurmdbd -D
wait_ready 30-slurmdbd sacctmgr -n list cluster
sacctmgr -n list cluster format=cluster | grep -qw "$cluster" ||
  sacctmgr -i add cluster "$cluster" >/dev/null || fail "sacctmgr add cluster"

launch 40-slurmctld slurmctld -D -c -f "$SLURM_CONF"
wait_ready 40-slurmctld bash -c "scontrol ping | grep -q UP"

launch 50-slurmd slurmd -D -N localhost -f "$SLURM_CONF"
wait_ready 50-slurmd bash -c "sinfo -h -N -o %t | grep -qx idle"

# --- account and user, guarded against "already exists" ------------------------------------------
sacctmgr -n list account format=account | grep -qw "$account" ||
  sacctmgr -i add account "$account" cluster="$cluster" description=budmap-ci organization=budmap \
    >/dev/null || fail "sacctmgr add account"
for user in root ${SUDO_USER:-}; do
  sacctmgr -n list association user="$user" account="$account" format=user | grep -qw "$user" ||
    sacctmgr -i add user "$user" account="$account" cluster="$cluster" >/dev/null ||
    fail "sacctmgr add user $user"
done

trap - ERR INT TERM
log "SLURM up in ${SECONDS}s: account=$account partition=$partition dir=$dir"
echo "$dir/env"
