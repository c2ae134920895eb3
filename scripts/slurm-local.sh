#!/usr/bin/env bash
# A real single-node Slurm on loopback, for tests and trying out `spheroid sweep --slurm`.
#
#   scripts/slurm-local.sh start DIR   # munged + slurmctld + slurmd; state, logs, sockets in DIR
#   scripts/slurm-local.sh stop DIR    # cancel jobs, stop the daemons (by their saved PIDs)
#
# After `start`, use the cluster with:  export SLURM_CONF=DIR/slurm.conf
# (written to DIR/env as well). Needs root and the Debian packages
#   apt-get install -y --no-install-recommends slurmctld slurmd slurm-client munge
# Exit codes of `start`: 0 up (node idle), 3 a program is missing, 4 a daemon did not come up
# (see DIR/log/). Ports: SLURM_LOCAL_CTLD_PORT (default 6817), SLURM_LOCAL_SLURMD_PORT (6818).
# Settings from measurements on this kind of machine: see the notes beside the specs
# (cgroup-free proctrack/task plugins, loopback-only sockets, no scheduling delay).
set -euo pipefail

usage() { echo "usage: $0 start|stop DIR" >&2; exit 2; }
[ $# -eq 2 ] || usage
cmd=$1
dir=$(realpath -m "$2")

pid_alive() { [ -n "${1:-}" ] && kill -0 "$1" 2>/dev/null; }

stop() {
  export SLURM_CONF="$dir/slurm.conf"
  if [ -f "$SLURM_CONF" ] && command -v scancel >/dev/null; then
    # Running tasks outlive slurmd: cancel them first.
    timeout 10 scancel --quiet --user="$(id -un)" 2>/dev/null || true
    for _ in $(seq 1 20); do
      [ -z "$(timeout 5 squeue -h -o %i 2>/dev/null || true)" ] && break
      sleep 0.25
    done
  fi
  for name in slurmd slurmctld munged; do
    f="$dir/$name.pid.saved"
    [ -f "$f" ] || continue
    p=$(cat "$f")
    if pid_alive "$p"; then
      kill -TERM "$p" 2>/dev/null || true
      for _ in $(seq 1 40); do pid_alive "$p" || break; sleep 0.1; done
      pid_alive "$p" && kill -KILL "$p" 2>/dev/null || true
    fi
    rm -f "$f"
  done
}

start() {
  for b in munged mungekey slurmctld slurmd sbatch squeue sinfo scontrol scancel; do
    command -v "$b" >/dev/null || { echo "slurm-local: '$b' is not installed" >&2; exit 3; }
  done
  mkdir -p "$dir"/{munge,spool,state,log}
  chmod 700 "$dir/munge"
  host=$(hostname -s)
  cpus=$(nproc)
  mem=$(free -m | awk '/^Mem:/ {print int($2 * 0.9)}')
  ctld_port=${SLURM_LOCAL_CTLD_PORT:-6817}
  slurmd_port=${SLURM_LOCAL_SLURMD_PORT:-6818}
  sock="$dir/munge/munge.socket"

  [ -f "$dir/munge/munge.key" ] || mungekey --create --keyfile="$dir/munge/munge.key" >/dev/null
  chmod 600 "$dir/munge/munge.key"
  munged --force --socket="$sock" --key-file="$dir/munge/munge.key" \
    --pid-file="$dir/munge/munged.pid" --log-file="$dir/log/munged.log" \
    --seed-file="$dir/munge/munged.seed" >/dev/null 2>&1 || { echo "slurm-local: munged failed (see $dir/log/munged.log)" >&2; exit 4; }
  for _ in $(seq 1 50); do [ -s "$dir/munge/munged.pid" ] && break; sleep 0.1; done
  cp "$dir/munge/munged.pid" "$dir/munged.pid.saved"

  cat >"$dir/slurm.conf" <<EOF
ClusterName=spheroid-local
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
CommunicationParameters=NoInAddrAny,NoCtldInAddrAny
AuthType=auth/munge
AuthInfo=socket=$sock
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerParameters=batch_sched_delay=0
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MailProg=/bin/true
MinJobAge=300
ReturnToService=2
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  echo "export SLURM_CONF=$dir/slurm.conf" >"$dir/env"
  export SLURM_CONF="$dir/slurm.conf"

  nohup slurmctld -D -c -i -f "$SLURM_CONF" >"$dir/log/slurmctld.out" 2>&1 &
  echo $! >"$dir/slurmctld.pid.saved"
  nohup slurmd -D -N "$host" -f "$SLURM_CONF" >"$dir/log/slurmd.out" 2>&1 &
  echo $! >"$dir/slurmd.pid.saved"

  for _ in $(seq 1 100); do
    state=$(timeout 5 sinfo -h -N -o %T 2>/dev/null | head -1 || true)
    if [ "$state" = "idle" ]; then
      echo "slurm-local: node $host idle; export SLURM_CONF=$SLURM_CONF"
      return 0
    fi
    sleep 0.2
  done
  echo "slurm-local: the node did not become idle (state '${state:-none}'); logs in $dir/log" >&2
  stop
  exit 4
}

case $cmd in
  start) start ;;
  stop) stop ;;
  *) usage ;;
esac
