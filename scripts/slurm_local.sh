#!/usr/bin/env bash
# A one-node Slurm cluster on localhost, for tests and for trying a plan
# before a real cluster: Debian's slurm-wlm and munge, daemons started by
# hand (no systemd), every file of the cluster in one directory.
#
#   scripts/slurm_local.sh install          apt-get install slurm-wlm munge (if missing)
#   scripts/slurm_local.sh start DIR        write DIR/slurm.conf, start munged, slurmctld, slurmd
#   scripts/slurm_local.sh stop DIR         stop the daemons started in DIR, by their PIDs
#
# After `start`, use the cluster with `SLURM_CONF=DIR/slurm.conf sbatch ...`
# (the script prints the line to export). `stop` kills only the PIDs it
# recorded in DIR, never other daemons.
set -euo pipefail

die() {
  echo "slurm_local.sh: $*" >&2
  exit 1
}

cmd=${1:-}
case "$cmd" in
install)
  if command -v slurmctld >/dev/null && command -v munged >/dev/null; then
    exit 0
  fi
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
  exit 0
  ;;
start | stop) ;;
*) die "usage: $0 install | start DIR | stop DIR" ;;
esac

dir=${2:-}
[ -n "$dir" ] || die "$cmd needs a directory"
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)

stop_pid() {
  local f=$1 pid
  [ -f "$f" ] || return 0
  pid=$(cat "$f")
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 50); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.1
    done
    kill -9 "$pid" 2>/dev/null || true
  fi
  rm -f "$f"
}

if [ "$cmd" = stop ]; then
  stop_pid "$dir/slurmd.pid"
  stop_pid "$dir/slurmctld.pid"
  stop_pid "$dir/munged.pid"
  exit 0
fi

for b in munged slurmctld slurmd sbatch; do
  command -v "$b" >/dev/null || die "$b not found: run '$0 install' first"
done
[ "$(id -u)" = 0 ] || die "start needs root (slurmd runs jobs as their user)"

mkdir -p "$dir/state" "$dir/spool" "$dir/log" "$dir/munge"
chown munge:munge "$dir/munge"
chmod 700 "$dir/munge"
# munge: a key of the cluster's own and a socket inside DIR.
key="$dir/munge/munge.key"
if [ ! -f "$key" ]; then
  head -c 1024 /dev/urandom >"$key"
  chown munge:munge "$key"
  chmod 400 "$key"
fi
socket="$dir/munge/munge.socket"
# munged insists on a non-world-writable directory tree for its socket and
# log; run it as the munge user.
runuser -u munge -- munged --key-file="$key" --socket="$socket" \
  --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge/munged.log" \
  --seed-file="$dir/munge/munged.seed" --force
for _ in $(seq 50); do
  [ -S "$socket" ] && break
  sleep 0.1
done
[ -S "$socket" ] || die "munged did not start (see $dir/munge/munged.log)"
cp "$dir/munge/munged.pid" "$dir/munged.pid"

cpus=$(nproc)
mem=$(awk '/MemTotal/ {printf "%d", $2 / 1024 * 0.9}' /proc/meminfo)
cat >"$dir/slurm.conf" <<EOF
# Written by scripts/slurm_local.sh: a one-node cluster on localhost.
ClusterName=umbral-local
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
ReturnToService=2
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MaxArraySize=10001
NodeName=localhost CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$dir/slurm.conf"
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
# Wait for the node to be up.
for _ in $(seq 100); do
  if sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
    echo "export SLURM_CONF=$SLURM_CONF"
    exit 0
  fi
  sleep 0.2
done
sinfo >&2 || true
die "the node did not come up (see $dir/log/)"
