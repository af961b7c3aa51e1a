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
#                              PIDs in their pid files (SIGTERM, up to 10 s, then SIGKILL), never
#                              by name. Safe to call twice or after a failed start.
#
# Exit codes of start: 0 ready; 77 this machine cannot run the cluster (not root, binaries
# missing, a daemon exits at start); exactly one line on stderr then says why, the daemons' logs
# stay in DIR. 1: usage error, or the daemons ran but the node did not become idle in time (their
# log tails then go to stderr). start stops whatever it had started when it fails.
#
# Clients find the cluster through SLURM_CONF alone: slurm.conf's AuthInfo=socket=DIR/munge.socket
# makes sbatch & co. and both daemons use DIR's munged. Finished jobs stay visible to
# `scontrol show job` for MinJobAge (600 s) and are logged to DIR/jobcomp.log (jobcomp/filetxt);
# sacct does not work (it needs slurmdbd and a database). LOCAL_SLURM_EXTRA_CONF: lines appended
# to slurm.conf (a later key wins). The first job after start waits ~3 s for slurmctld's first
# scheduling pass; later ones start within ~1 s. A job whose afterok dependency failed stays
# PENDING (Reason=DependencyNeverSatisfied) until scancel'ed, unless kill_invalid_depend is set.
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
STARTED=""
skip() {
  [ -z "$STARTED" ] || stop_cluster >/dev/null 2>&1 || true
  echo "$PROG: $*" >&2
  exit 77
}

# last_error NAME: the last fatal line, else the last error line, of the daemon's stderr
# (DIR/NAME.out, before its log is opened) and log (DIR/NAME.log), for the one-line reason.
last_error() {
  local lines line
  # Skip the errors every start logs here: no PMIx, no saved state in a new StateSaveLocation.
  lines=$(cat "$DIR/$1.out" "$DIR/$1.log" 2>/dev/null | grep -iE 'error|fatal' |
    grep -vE 'pmix|MPI: Cannot create context|state file|NOTE: Trying backup' || true)
  line=$(grep -i fatal <<<"$lines" | tail -n 1 || true)
  [ -n "$line" ] || line=$(tail -n 1 <<<"$lines")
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

# tree PID: PID's descendants, deepest first, then PID.
tree() {
  local c
  for c in $(ps -o pid= --ppid "$1" 2>/dev/null); do tree "$c"; done
  echo "$1"
}

stop_cluster() {
  # Jobs first: their slurmstepd processes outlive slurmd, so ask slurmctld to end them. %F is
  # the array's job id (scancel refuses a task's own job id) or the plain job's id.
  if [ -n "$(pid_of slurmctld)" ] && [ -n "$(pid_of slurmd)" ]; then
    local ids i node
    export SLURM_CONF="$DIR/slurm.conf"
    ids=$(timeout 10 squeue -h -o %F 2>/dev/null | sort -u || true)
    if [ -n "$ids" ]; then
      # shellcheck disable=SC2086  # one job id per word
      timeout 10 scancel $ids 2>/dev/null || true
      # Wait (<= 10 s) until no job is left and no slurmstepd socket (NODE_JOB.STEP) remains.
      node=$(sed -n 's/^NodeName=\([^ ]*\).*/\1/p' "$SLURM_CONF")
      for ((i = 0; i < 100; i++)); do
        [ -z "$(timeout 5 squeue -h -o %F 2>/dev/null || true)" ] &&
          ! compgen -G "$DIR/spool/${node}_[0-9]*" >/dev/null && break
        sleep 0.1
      done
    fi
  fi
  # Together: each takes about 2 s to exit, and neither daemon needs munged to shut down.
  stop_pids slurmd slurmctld munged
  # Last resort: a slurmstepd still listening on its socket in DIR/spool, with its job's processes.
  if command -v ss >/dev/null 2>&1; then
    local stepd pid
    for stepd in $(ss -Hxlp 2>/dev/null | grep -F " $DIR/spool/" | grep -o 'pid=[0-9]*' |
      cut -d= -f2 | sort -u); do
      for pid in $(tree "$stepd"); do kill -KILL "$pid" 2>/dev/null || true; done
    done
  fi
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
  PATH="$PATH:/usr/sbin:/sbin"  # the daemons live there, outside a non-login root's PATH maybe
  for b in munged slurmctld slurmd sinfo sbatch squeue scontrol scancel; do
    command -v "$b" >/dev/null 2>&1 ||
      skip "$b not found (install Debian's slurm-wlm and munge: .ci/install-deps)"
  done
  if [ -n "$(pid_of slurmctld)$(pid_of slurmd)$(pid_of munged)" ]; then
    echo "$PROG: a cluster is already running in $DIR (stop it first)" >&2
    exit 1
  fi
  rm -f "$DIR"/{munged,slurmctld,slurmd}.pid  # stale ones from a cluster stopped before
  STARTED=1

  # munged insists that every directory above its socket is searchable by all (o+x) and that
  # the key is private; 0711 keeps DIR's listing private.
  chmod 0711 "$DIR"
  mkdir -p "$DIR/state" "$DIR/spool"
  rm -f "$DIR/munge.key"
  # mungekey (munge >= 0.5.14), else 1024 random bits straight from dd.
  mungekey --create --keyfile="$DIR/munge.key" --bits=1024 >/dev/null 2>&1 ||
    dd if=/dev/urandom of="$DIR/munge.key" bs=128 count=1 status=none
  chmod 0400 "$DIR/munge.key"
  munged --key-file="$DIR/munge.key" --socket="$DIR/munge.socket" \
    --pid-file="$DIR/munged.pid" --log-file="$DIR/munged.log" --seed-file="$DIR/munged.seed" \
    </dev/null >>"$DIR/munged.out" 2>&1 ||
    skip "munged did not start: $(last_error munged) (see $DIR/munged.log)"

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
  if [ -n "${LOCAL_SLURM_EXTRA_CONF:-}" ]; then
    printf '%s\n' "$LOCAL_SLURM_EXTRA_CONF" >>"$DIR/slurm.conf"
  fi
  : >"$DIR/plugstack.conf"
  printf 'export SLURM_CONF=%q\n' "$DIR/slurm.conf" >"$DIR/env.sh"
  export SLURM_CONF="$DIR/slurm.conf"

  slurmctld -f "$SLURM_CONF" </dev/null >>"$DIR/slurmctld.out" 2>&1 ||
    skip "slurmctld did not start: $(last_error slurmctld) (see $DIR/slurmctld.log)"
  slurmd -f "$SLURM_CONF" -N "$host" </dev/null >>"$DIR/slurmd.out" 2>&1 ||
    skip "slurmd did not start: $(last_error slurmd) (see $DIR/slurmd.log)"

  # Both daemons fork and return at once; the child writes its pid file soon after. A daemon
  # has died (bad config, port taken, ...) when its pid file names no live process, or when it
  # wrote none in 5 s.
  local started=$SECONDS deadline=$((SECONDS + TIMEOUT)) state="" name
  while [ "$SECONDS" -lt "$deadline" ]; do
    for name in munged slurmctld slurmd; do
      if [ -z "$(pid_of "$name")" ] &&
        { [ -e "$DIR/$name.pid" ] || [ $((SECONDS - started)) -ge 5 ]; }; then
        skip "$name exited at start: $(last_error "$name") (see $DIR/$name.log)"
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
# slurm.conf values cannot hold blanks or '#', and a Unix socket path has at most 107 bytes.
case "$DIR" in *[[:space:]#]*)
  echo "$PROG: $DIR: no blanks or '#' allowed in DIR" >&2
  exit 1
  ;;
esac
[ ${#DIR} -le 80 ] || { echo "$PROG: $DIR: longer than 80 characters" >&2; exit 1; }
case "$1" in
  start) start_cluster ;;
  stop) stop_cluster ;;
  *) usage ;;
esac
