#!/bin/bash
# A one-node Slurm cluster on localhost for the farm tests (docs/farm.md): munged, slurmctld and
# slurmd from Debian's slurm-wlm and munge, run as root, with a configuration, key, sockets, ports
# and state of their own under one folder, so that it never touches /etc/slurm or /run/munge and
# several instances (two worktrees, CI) can run side by side.
#
#   tests/farm/slurm_local.sh start [DIR]   # prints `export SLURM_CONF=DIR/slurm.conf`
#   tests/farm/slurm_local.sh stop  [DIR]
#   tests/farm/slurm_local.sh status [DIR]
#
# DIR defaults to $LUCENT_SLURM_DIR or /tmp/lucent-slurm. Client commands (sbatch, squeue,
# scancel, scontrol) find this cluster through SLURM_CONF. start on a running instance stops it
# first, and stop only kills the daemons whose pid files are in DIR.
set -euo pipefail

cmd=${1:-}
dir=${2:-${LUCENT_SLURM_DIR:-/tmp/lucent-slurm}}

die() { echo "slurm_local: $*" >&2; exit 1; }

# A free TCP port on localhost (the kernel picks it; bound and closed at once).
free_port() {
  /usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

# Kills the daemon whose pid file is $1 (SIGTERM, then SIGKILL after 10 s) and waits for it.
stop_pid() {
  local f=$1 pid
  [ -s "$f" ] || return 0
  pid=$(cat "$f")
  if kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid" 2>/dev/null || true
    for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -0 "$pid" 2>/dev/null && kill -KILL "$pid" 2>/dev/null || true
  fi
  rm -f "$f"
}

stop() {
  [ -d "$dir" ] || return 0
  # Jobs still running hold slurmstepd processes; slurmd stops them when it is told to shut down.
  stop_pid "$dir/run/slurmd.pid"
  stop_pid "$dir/run/slurmctld.pid"
  stop_pid "$dir/run/munged.pid"
  # slurmstepd of a killed slurmd can outlive it: end those of this instance (their spool is ours).
  local p
  for p in $(pgrep -x slurmstepd 2>/dev/null || true); do
    if tr '\0' ' ' <"/proc/$p/cmdline" 2>/dev/null | grep -q -- "$dir/"; then kill -KILL "$p" 2>/dev/null || true; fi
  done
}

wait_for() {  # wait_for SECONDS DESCRIPTION COMMAND...
  local n=$(($1 * 10)) what=$2
  shift 2
  for _ in $(seq "$n"); do "$@" >/dev/null 2>&1 && return 0; sleep 0.1; done
  echo "slurm_local: timed out waiting for $what; logs:" >&2
  tail -n 20 "$dir"/log/*.log >&2 || true
  return 1
}

start() {
  [ "$(id -u)" = 0 ] || die "run as root (slurmd must start jobs as their user)"
  for b in munged slurmctld slurmd sbatch; do command -v "$b" >/dev/null || die "$b not found: apt-get install slurm-wlm munge"; done
  stop
  rm -rf "$dir/state" "$dir/spool" "$dir/log" "$dir/run" "$dir/munge"
  mkdir -p "$dir/state" "$dir/spool" "$dir/log" "$dir/run" "$dir/munge"
  chmod 0700 "$dir/munge"

  # munge: a fresh key per instance; its own socket, pid, seed and log. --force: the folders are
  # root-owned but under /tmp, whose sticky world-writable bit munged would otherwise refuse.
  mungekey --create --keyfile "$dir/munge/munge.key" --force >/dev/null 2>&1 ||
    dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
  chmod 0400 "$dir/munge/munge.key"
  munged --force --socket "$dir/munge/munge.socket" --key-file "$dir/munge/munge.key" \
    --pid-file "$dir/run/munged.pid" --seed-file "$dir/munge/munged.seed" --log-file "$dir/log/munged.log"
  wait_for 10 munged munge --socket "$dir/munge/munge.socket" -n

  local host ctl_port d_port hw
  host=$(hostname -s)
  ctl_port=$(free_port)
  d_port=$(free_port)
  # The node line as slurmd measures this machine, so the node is never drained for a mismatch.
  hw=$(slurmd -C | head -n 1 | sed -e "s/^NodeName=[^ ]*/NodeName=$host NodeAddr=127.0.0.1/")
  cat >"$dir/slurm.conf" <<EOF
# Written by tests/farm/slurm_local.sh: a one-node test cluster; delete DIR to forget it.
ClusterName=lucent-$(basename "$dir" | tr -c 'a-zA-Z0-9\n' '-')
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctl_port
SlurmdPort=$d_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/run/slurmctld.pid
SlurmdPidFile=$dir/run/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
# No cgroups in containers: track job processes by parent pid, bind nothing.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/log/jobcomp.txt
MpiDefault=none
SwitchType=switch/none
# Cores and memory are consumable, as on a real cluster: --cpus-per-task and --mem decide how
# many array tasks share the node.
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
# Finished jobs stay visible to scontrol for 10 minutes (there is no accounting database).
MinJobAge=600
KillWait=5
InactiveLimit=0
SlurmctldTimeout=30
SlurmdTimeout=30
$hw State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF
  export SLURM_CONF="$dir/slurm.conf"
  slurmctld -f "$SLURM_CONF" -i
  wait_for 20 slurmctld scontrol ping
  slurmd -f "$SLURM_CONF"
  # The node is up once sinfo reports it idle (or mixed/allocated, if jobs were waiting).
  wait_for 30 "slurmd to register" sh -c "sinfo -h -N -o '%T' | grep -Eq '^(idle|mixed|allocated)'"
  echo "export SLURM_CONF=$SLURM_CONF"
}

case "$cmd" in
  start) start ;;
  stop) stop ;;
  status)
    export SLURM_CONF="$dir/slurm.conf"
    scontrol ping && sinfo -N
    ;;
  *) die "usage: $0 start|stop|status [DIR]" ;;
esac
