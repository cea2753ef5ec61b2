#!/usr/bin/env bash
# A one-node SLURM on this machine, for testing sharded runs for real: Debian's slurm-wlm
# and munge, loopback only, every file (config, state, spool, logs, pids, munge key and
# socket) under one folder.
#
#   scripts/slurm/local-cluster.sh install        # apt-get install slurm-wlm munge (if missing)
#   scripts/slurm/local-cluster.sh start DIR      # write DIR/slurm.conf, start munged, slurmctld, slurmd
#   scripts/slurm/local-cluster.sh env DIR        # print the exports that point sbatch & co at it
#   scripts/slurm/local-cluster.sh stop DIR       # stop the daemons (by their pid files)
#
# After `start`, `eval "$(scripts/slurm/local-cluster.sh env DIR)"` makes sbatch, squeue and
# sacct talk to this cluster. Runs as root (SlurmUser=root), as CI does.
# BLISS_SLURM_PORT (default 16817) is slurmctld's port and the next one slurmd's, so two
# such clusters can run side by side.
set -euo pipefail

cmd=${1:-}
dir=${2:-}
port=${BLISS_SLURM_PORT:-16817}

install() {
  if command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null \
    && command -v sbatch >/dev/null; then
    return 0
  fi
  echo "local-cluster: installing slurm-wlm and munge" >&2
  export DEBIAN_FRONTEND=noninteractive
  local sudo=""
  [ "$(id -u)" -ne 0 ] && sudo=sudo
  if ! $sudo apt-get install -y --no-install-recommends slurm-wlm munge >/dev/null 2>&1; then
    $sudo apt-get update -qq
    $sudo apt-get install -y --no-install-recommends slurm-wlm munge >/dev/null
  fi
}

need_dir() {
  if [ -z "$dir" ]; then
    echo "usage: $0 $cmd DIR" >&2
    exit 2
  fi
  mkdir -p "$dir"
  dir=$(cd "$dir" && pwd)
}

env_lines() {
  echo "export SLURM_CONF='$dir/slurm.conf'"
}

start() {
  need_dir
  install
  local host cpus
  host=$(hostname -s)
  cpus=$(nproc)
  mkdir -p "$dir/state" "$dir/spool" "$dir/log" "$dir/munge"
  chmod 700 "$dir/munge"
  # munge: a key and a socket of our own, so a system munged (if any) is left alone.
  if [ ! -f "$dir/munge/munge.key" ]; then
    dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
    chmod 400 "$dir/munge/munge.key"
  fi
  munged --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/munge.socket" \
    --pid-file="$dir/munge/munged.pid" --log-file="$dir/log/munged.log" --seed-file="$dir/munge/seed"
  cat >"$dir/slurm.conf" <<CONF
ClusterName=bliss-local
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SchedulerType=sched/backfill
MaxArraySize=100001
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF="$dir/slurm.conf"
  slurmctld -f "$dir/slurm.conf"
  slurmd -f "$dir/slurm.conf"
  # Ready when the node is idle.
  for _ in $(seq 1 100); do
    if sinfo -h -o '%T' 2>/dev/null | grep -qE '^(idle|mixed)'; then
      echo "local-cluster: up ($host, $cpus CPUs); eval \"\$($0 env $dir)\"" >&2
      return 0
    fi
    sleep 0.2
  done
  echo "local-cluster: the node did not come up; logs in $dir/log" >&2
  sinfo >&2 || true
  tail -n 20 "$dir/log/"*.log >&2 || true
  exit 1
}

stop() {
  need_dir
  for p in slurmd slurmctld munge/munged; do
    if [ -f "$dir/$p.pid" ]; then
      kill "$(cat "$dir/$p.pid")" 2>/dev/null || true
    fi
  done
  # Wait for them to go (slurmctld saves its state first).
  for _ in $(seq 1 50); do
    alive=0
    for p in slurmd slurmctld munge/munged; do
      [ -f "$dir/$p.pid" ] && kill -0 "$(cat "$dir/$p.pid")" 2>/dev/null && alive=1
    done
    [ $alive -eq 0 ] && return 0
    sleep 0.2
  done
  echo "local-cluster: a daemon did not stop" >&2
  exit 1
}

case "$cmd" in
  install) install ;;
  start) start ;;
  stop) stop ;;
  env) need_dir; env_lines ;;
  *)
    sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
    ;;
esac
