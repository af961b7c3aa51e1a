#!/usr/bin/env bash
# local_slurm.sh — a private, single-node SLURM cluster on localhost, living entirely in one
# directory, so that a test can exercise the real sbatch/squeue/scontrol/scancel (job arrays,
# --dependency, cancellation) without touching /etc, systemd or /run and without disturbing a
# cluster the machine may already have.
#
# Usage:
#   local_slurm.sh start DIR   DIR: an existing, empty-ish temporary directory owned by the caller.
#                              Writes DIR/munge.key (mode 0400), starts munged on DIR/munge.socket,
#                              writes DIR/slurm.conf (this machine as the only node, one default
#                              partition "debug", free TCP ports probed now), starts slurmctld and
#                              slurmd, waits (<= LOCAL_SLURM_TIMEOUT s, default 30) until sinfo
#                              shows the node idle, then writes DIR/env.sh and prints its line
#                              "export SLURM_CONF=DIR/slurm.conf" on stdout.
#   local_slurm.sh stop DIR    Cancels any jobs left, then stops slurmd, slurmctld and munged by the
#                              PIDs in their pid files (SIGTERM, up to 10 s, then SIGKILL). Never
#                              selects processes by name. Safe to call twice or after a failed start.
#
# Exit codes of start: 0 ready; 77 this machine cannot run the cluster (not root, binaries
# missing, a daemon exits at start); exactly one line on stderr then says why, the daemons' logs
# stay in DIR. 1: usage error, or the daemons ran but the node did not become idle in time (their
# log tails then go to stderr). start stops whatever it had started when it fails.
#
# Clients find the cluster through SLURM_CONF alone: slurm.conf's AuthInfo=socket=DIR/munge.socket
# makes sbatch & co. and both daemons use DIR's munged. Finished jobs stay visible to
# `scontrol show job` for MinJobAge (600 s) and are logged to DIR/jobcomp.log (jobcomp/filetxt);
# sacct does not work (it needs slurmdbd and a database).
#
# Needs Debian's slurm-wlm and munge (.ci/install-deps) and root (slurmd runs jobs as root here).
set -euo pipefail

PROG=local_slurm.sh
TIMEOUT=${LOCAL_SLURM_TIMEOUT:-30}

usage() {
  echo "usage: $PROG start|stop DIR" >&2
  exit 1
}

# skip WHY: the one-line "cannot run here" answer (exit 77) after undoing a partial start.
skip() {
  stop_cluster >/dev/null 2>&1 || true
  echo "$PROG: $*" >&2
  exit 77
}

# last_error LOG: the last error line of a daemon's log, for the one-line reason.
last_error() {
  local line=""
  # Skip the errors every start logs here: PMIx missing, no saved state in a new StateSaveLocation.
  [ -r "$1" ] && line=$(grep -iE 'error|fatal' "$1" |
    grep -vE 'pmix|MPI: Cannot create context|state file|NOTE: Trying backup' | tail -n 1 || true)
  echo "${line:-no error logged}"
}

# pid_of NAME: the live PID in DIR/NAME.pid whose command line mentions DIR (so a recycled PID of
# an unrelated process is never signalled); empty when there is none.
pid_of() {
  local f="$DIR/$1.pid" pid
  [ -r "$f" ] || return 0
  pid=$(tr -dc '0-9' <"$f")
  [ -n "$pid" ] && [ -r "/proc/$pid/cmdline" ] || return 0
  tr '\0' ' ' <"/proc/$pid/cmdline" | grep -qF -- "$DIR/" || return 0
  echo "$pid"
}

# stop_pids NAME...: SIGTERM the daemons named, wait up to 10 s for them to exit, then SIGKILL.
stop_pids() {
  local pids=() name pid i
  for name in "$@"; do
    pid=$(pid_of "$name")
    if [ -n "$pid" ]; then
      pids+=("$pid")
      kill -TERM "$pid" 2>/dev/null || true
    fi
  done
  [ ${#pids[@]} -gt 0 ] || return 0
  for ((i = 0; i < 100; i++)); do
    local alive=()
    for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive+=("$pid"); done
    [ ${#alive[@]} -eq 0 ] && return 0
    sleep 0.1
  done
  for pid in "${alive[@]}"; do kill -KILL "$pid" 2>/dev/null || true; done
}

stop_cluster() {
  # Jobs first: their slurmstepd processes outlive slurmd, so ask slurmctld to end them.
  if [ -n "$(pid_of slurmctld)" ] && [ -n "$(pid_of slurmd)" ]; then
    local ids i node
    export SLURM_CONF="$DIR/slurm.conf"
    ids=$(timeout 10 squeue -h -o %A 2>/dev/null || true)
    if [ -n "$ids" ]; then
      # shellcheck disable=SC2086  # one job id per word
      timeout 10 scancel $ids 2>/dev/null || true
      # Wait (<= 10 s) until no job is left and no slurmstepd socket (NODE_JOB.STEP) remains.
      node=$(sed -n 's/^NodeName=\([^ ]*\).*/\1/p' "$SLURM_CONF")
      for ((i = 0; i < 100; i++)); do
        [ -z "$(timeout 5 squeue -h -o %A 2>/dev/null || true)" ] &&
          ! compgen -G "$DIR/spool/${node}_[0-9]*" >/dev/null && break
        sleep 0.1
      done
    fi
  fi
  # Together: each takes about 2 s to exit, and neither daemon needs munged to shut down.
  stop_pids slurmd slurmctld munged
}

# free_port: sets PORT to a random TCP port in 20000-59999 that nothing uses now and that was not
# picked before (PICKED).
free_port() {
  local p tries
  for ((tries = 0; tries < 200; tries++)); do
    p=$((20000 + (RANDOM * 32768 + RANDOM) % 40000))
    case " ${PICKED:-} " in *" $p "*) continue ;; esac
    if command -v ss >/dev/null 2>&1; then
      [ -z "$(ss -Htan "( sport = :$p )" 2>/dev/null)" ] || continue
    elif (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then
      continue
    fi
    PICKED="${PICKED:-} $p"
    PORT=$p
    return 0
  done
  return 1
}

start_cluster() {
  [ "$(id -u)" -eq 0 ] || skip "needs root (slurmd runs the jobs and must be root)"
  local b
  for b in munged slurmctld slurmd sinfo sbatch squeue scontrol scancel; do
    command -v "$b" >/dev/null 2>&1 || PATH="$PATH:/usr/sbin:/sbin" command -v "$b" >/dev/null 2>&1 ||
      skip "$b not found (install Debian's slurm-wlm and munge: .ci/install-deps)"
  done
  PATH="$PATH:/usr/sbin:/sbin"
  if [ -n "$(pid_of slurmctld)$(pid_of slurmd)$(pid_of munged)" ]; then
    echo "$PROG: a cluster is already running in $DIR (stop it first)" >&2
    exit 1
  fi

  # munged insists that every directory above its socket is searchable by all (o+x) and that
  # the key is private; 0711 keeps DIR's listing private.
  chmod 0711 "$DIR"
  mkdir -p "$DIR/state" "$DIR/spool"
  rm -f "$DIR/munge.key"
  if command -v mungekey >/dev/null 2>&1 || [ -x /usr/sbin/mungekey ]; then
    mungekey --create --keyfile="$DIR/munge.key" --bits=1024 >/dev/null 2>&1 ||
      dd if=/dev/urandom of="$DIR/munge.key" bs=128 count=1 status=none
  else
    dd if=/dev/urandom of="$DIR/munge.key" bs=128 count=1 status=none
  fi
  chmod 0400 "$DIR/munge.key"
  munged --key-file="$DIR/munge.key" --socket="$DIR/munge.socket" \
    --pid-file="$DIR/munged.pid" --log-file="$DIR/munged.log" --seed-file="$DIR/munged.seed" \
    </dev/null >>"$DIR/munged.out" 2>&1 ||
    skip "munged did not start: $(last_error "$DIR/munged.log") (see $DIR/munged.log)"

  # The node: this machine as slurmd sees it (CPUs, sockets, cores, threads, memory), so that
  # slurmd's registration matches; nproc when slurmd -C says nothing usable.
  local host node ctld_port slurmd_port
  host=$(hostname -s)
  node=$(slurmd -C 2>/dev/null | grep -m1 '^NodeName=' || true)
  if [ -n "$node" ]; then
    node="NodeName=$host ${node#NodeName=* }"
  else
    node="NodeName=$host CPUs=$(nproc)"
  fi
  free_port || skip "found no free TCP port"
  ctld_port=$PORT
  free_port || skip "found no free TCP port"
  slurmd_port=$PORT

  cat >"$DIR/slurm.conf" <<EOF
# Written by $PROG start $DIR: a private one-node cluster, see that script.
ClusterName=fringe
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=$(id -un)
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$DIR/munge.socket
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/slurmctld.log
SlurmdLogFile=$DIR/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
PlugStackConfig=$DIR/plugstack.conf
MailProg=/bin/true
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$DIR/jobcomp.log
SchedulerType=sched/backfill
# Start a batch job as soon as it is submitted or eligible (the default can wait 3 s).
SchedulerParameters=batch_sched_delay=0
MpiDefault=none
ReturnToService=2
MinJobAge=600
KillWait=5
InactiveLimit=0
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  # A caller's extra lines, e.g. "SchedulerParameters=batch_sched_delay=0,kill_invalid_depend".
  [ -z "${LOCAL_SLURM_EXTRA_CONF:-}" ] || printf '%s\n' "$LOCAL_SLURM_EXTRA_CONF" >>"$DIR/slurm.conf"
  : >"$DIR/plugstack.conf"
  printf 'export SLURM_CONF=%q\n' "$DIR/slurm.conf" >"$DIR/env.sh"
  export SLURM_CONF="$DIR/slurm.conf"

  slurmctld -f "$SLURM_CONF" </dev/null >>"$DIR/slurmctld.out" 2>&1 ||
    skip "slurmctld did not start: $(last_error "$DIR/slurmctld.log") (see $DIR/slurmctld.log)"
  slurmd -f "$SLURM_CONF" -N "$host" </dev/null >>"$DIR/slurmd.out" 2>&1 ||
    skip "slurmd did not start: $(last_error "$DIR/slurmd.log") (see $DIR/slurmd.log)"

  # Both daemons fork and return at once; the child writes its pid file soon after, so a daemon
  # with no live PID two seconds on has died (bad config, port taken, ...).
  local started=$SECONDS deadline=$((SECONDS + TIMEOUT)) state="" name
  while [ "$SECONDS" -lt "$deadline" ]; do
    for name in munged slurmctld slurmd; do
      if [ $((SECONDS - started)) -ge 2 ] && [ -z "$(pid_of "$name")" ]; then
        skip "$name exited at start: $(last_error "$DIR/$name.log") (see $DIR/$name.log)"
      fi
    done
    state=$(timeout 5 sinfo -h -n "$host" -o %t 2>/dev/null || true)
    [ "$state" = idle ] && break
    sleep 0.2
  done
  if [ "$state" != idle ]; then
    for name in munged slurmctld slurmd; do
      echo "==== $DIR/$name.log (tail)" >&2
      tail -n 30 "$DIR/$name.log" >&2 2>/dev/null || true
    done
    stop_cluster >/dev/null 2>&1 || true
    echo "$PROG: node $host not idle after ${TIMEOUT} s (state '${state:-none}')" >&2
    exit 1
  fi
  cat "$DIR/env.sh"
}

[ $# -eq 2 ] || usage
[ -d "$2" ] || { echo "$PROG: $2 is not a directory" >&2; exit 1; }
DIR=$(cd "$2" && pwd -P)
case "$1" in
  start) start_cluster ;;
  stop) stop_cluster ;;
  *) usage ;;
esac
