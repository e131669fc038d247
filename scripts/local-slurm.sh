#!/usr/bin/env bash
# A real one-node Slurm cluster on this machine, for the `slurm` integration tests and for trying
# `mp1bench sweep --executor slurm` without a cluster.
#
#   scripts/local-slurm.sh start    install slurmctld/slurmd/slurm-client/munge if missing, write a
#                                   one-node slurm.conf (host name, cores, memory read now), start
#                                   munged, slurmctld and slurmd, wait until `sinfo` shows the node idle
#   scripts/local-slurm.sh stop     stop the daemons this script started (by the pids in their pid files)
#   scripts/local-slurm.sh status   one line per daemon and the node's state; exit 0 only if all are up
#
# Needs root (Debian/Ubuntu, apt). Idempotent: `start` on a running cluster and `stop` on a stopped
# one do nothing. State, logs and pid files live under $MP1BENCH_SLURM_STATE (default
# /var/lib/mp1bench-slurm); the config goes to /etc/slurm/slurm.conf (where sbatch and sinfo look),
# which is never overwritten unless this script wrote it. Each `start` of a stopped cluster starts
# from a clean controller state (jobs of an earlier start are forgotten).
set -euo pipefail

STATE=${MP1BENCH_SLURM_STATE:-/var/lib/mp1bench-slurm}
CONF=/etc/slurm/slurm.conf
MARK="# written by mp1bench scripts/local-slurm.sh"
LOG=$STATE/log
RUN=$STATE/run
MUNGE_KEY=/etc/munge/munge.key
MUNGE_SOCKET_DIR=/run/munge

die() { echo "local-slurm: error: $*" >&2; exit 1; }
say() { echo "local-slurm: $*"; }

alive() {  # alive PIDFILE: the pid in it names a live process (readable by any user)
    local pid
    [[ -r $1 ]] && pid=$(cat "$1") && [[ $pid =~ ^[0-9]+$ && -d /proc/$pid ]]
}

log_tail() {  # log_tail FILE: its last lines, indented, for an error message
    if [[ -s $1 ]]; then
        echo "last lines of $1:"
        tail -n 15 "$1" | sed 's/^/    /'
    else
        echo "($1 is empty or missing)"
    fi
}

need_root() {
    [[ $(id -u) -eq 0 ]] || die "must run as root (the daemons run as root here): sudo $0 $*"
}

install_packages() {
    local missing=()
    command -v slurmctld >/dev/null || missing+=(slurmctld)
    command -v slurmd >/dev/null || missing+=(slurmd)
    command -v sbatch >/dev/null || missing+=(slurm-client)
    command -v munged >/dev/null || missing+=(munge)
    ((${#missing[@]} == 0)) && return 0
    command -v apt-get >/dev/null || die "missing ${missing[*]} and no apt-get to install them"
    say "installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >"$LOG/apt.log" 2>&1 || { log_tail "$LOG/apt.log" >&2; die "apt-get update failed"; }
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >>"$LOG/apt.log" 2>&1 \
        || { log_tail "$LOG/apt.log" >&2; die "apt-get install ${missing[*]} failed"; }
}

write_conf() {
    local host cpus mem_mib
    host=$(hostname -s)
    cpus=$(nproc)
    mem_mib=$(awk '/^MemTotal:/ {print int($2 / 1024)}' /proc/meminfo)
    mem_mib=$((mem_mib > 3072 ? mem_mib - 2048 : 1024))
    if [[ -e $CONF ]] && ! grep -qF "$MARK" "$CONF"; then
        die "$CONF exists and was not written by this script; not overwriting it"
    fi
    mkdir -p /etc/slurm "$STATE/ctld" "$STATE/slurmd" "$LOG" "$RUN"
    cat >"$CONF.tmp" <<EOF
$MARK
# One node ($host: $cpus CPUs, $mem_mib MiB for jobs); state in $STATE.
ClusterName=mp1bench
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
# a requeued job waits cred_expire seconds before it may start again (default 120)
AuthInfo=cred_expire=10
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
# schedule within seconds of a job becoming eligible (defaults: 60 s and 30 s)
SchedulerParameters=sched_interval=2,bf_interval=2
DefMemPerCPU=$((mem_mib / cpus))
ReturnToService=2
# requeue (submitit's checkpointing requeues a job on its time-limit signal)
JobRequeue=1
# time limits in whole minutes, enforced exactly: --signal arrives before the limit, then
# SIGTERM, then SIGKILL KillWait seconds later
OverTimeLimit=0
KillWait=30
InactiveLimit=0
MinJobAge=30
MaxArraySize=1001
StateSaveLocation=$STATE/ctld
SlurmdSpoolDir=$STATE/slurmd
SlurmctldPidFile=$RUN/slurmctld.pid
SlurmdPidFile=$RUN/slurmd.pid
SlurmctldLogFile=$LOG/slurmctld.log
SlurmdLogFile=$LOG/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mib State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
    mv "$CONF.tmp" "$CONF"
}

start_munge() {
    if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
        return 0  # a munged (ours or the system's) already answers
    fi
    if [[ ! -s $MUNGE_KEY ]]; then
        mkdir -p /etc/munge
        dd if=/dev/urandom of="$MUNGE_KEY" bs=1024 count=1 status=none
    fi
    chmod 400 "$MUNGE_KEY"
    mkdir -p "$MUNGE_SOCKET_DIR" /var/lib/munge /var/log/munge
    : >"$LOG/munged.log"
    munged --force --pid-file="$RUN/munged.pid" --log-file="$LOG/munged.log" \
        >>"$LOG/munged.log" 2>&1 || { log_tail "$LOG/munged.log" >&2; die "munged failed to start"; }
    for _ in $(seq 50); do
        munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && return 0
        sleep 0.1
    done
    log_tail "$LOG/munged.log" >&2
    die "munged started but does not answer"
}

start_daemon() {  # start_daemon NAME ARGS...: start it unless its pid file names a live process
    local name=$1; shift
    alive "$RUN/$name.pid" && return 0
    rm -f "$RUN/$name.pid"
    : >"$LOG/$name.log"
    "$name" "$@" >>"$LOG/$name.log" 2>&1 || { log_tail "$LOG/$name.log" >&2; die "$name failed to start"; }
    for _ in $(seq 100); do
        alive "$RUN/$name.pid" && return 0
        sleep 0.1
    done
    log_tail "$LOG/$name.log" >&2
    die "$name failed to start (no live process in $RUN/$name.pid)"
}

node_state() {  # the node's state as sinfo says it, or nothing (never fails)
    { sinfo -h -N -o '%T' 2>/dev/null || true; } | head -n 1
}

cmd_start() {
    need_root start
    mkdir -p "$LOG" "$RUN"
    install_packages
    if alive "$RUN/slurmctld.pid" && alive "$RUN/slurmd.pid" && [[ $(node_state) == idle || $(node_state) == mixed || $(node_state) == allocated ]]; then
        say "already running: $(sinfo -h -N -o '%N %T, %c CPUs, %m MiB')"
        return 0
    fi
    write_conf
    start_munge
    local clean=()
    alive "$RUN/slurmctld.pid" || clean=(-c)  # a fresh controller forgets old jobs
    start_daemon slurmctld "${clean[@]}"
    start_daemon slurmd
    local state=""
    for _ in $(seq 120); do
        state=$(node_state)
        case $state in
            idle | mixed | allocated) say "up: $(sinfo -h -N -o '%N %T, %c CPUs, %m MiB'), partition debug"; return 0 ;;
            down* | drain* | drained*) scontrol update NodeName="$(hostname -s)" State=RESUME >/dev/null 2>&1 || true ;;
        esac
        alive "$RUN/slurmctld.pid" || { log_tail "$LOG/slurmctld.log" >&2; die "slurmctld died"; }
        alive "$RUN/slurmd.pid" || { log_tail "$LOG/slurmd.log" >&2; die "slurmd died"; }
        sleep 0.5
    done
    { log_tail "$LOG/slurmctld.log"; log_tail "$LOG/slurmd.log"; } >&2
    die "node not idle after 60 s (sinfo says '${state:-nothing}')"
}

stop_pid() {  # stop_pid NAME: SIGTERM the pid in its pid file, SIGKILL after 15 s
    local file=$RUN/$1.pid pid
    if ! alive "$file"; then
        rm -f "$file"
        return 0
    fi
    pid=$(cat "$file")
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 150); do
        kill -0 "$pid" 2>/dev/null || { rm -f "$file"; say "stopped $1 ($pid)"; return 0; }
        sleep 0.1
    done
    kill -9 "$pid" 2>/dev/null || true
    rm -f "$file"
    say "killed $1 ($pid)"
}

cmd_stop() {
    need_root stop
    stop_pid slurmd
    stop_pid slurmctld
    stop_pid munged  # only a munged this script started has its pid file here
}

cmd_status() {
    local ok=0 name
    for name in munged slurmctld slurmd; do
        if alive "$RUN/$name.pid"; then
            echo "$name: running (pid $(cat "$RUN/$name.pid"))"
        elif [[ $name == munged ]] && munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
            echo "munged: running (not started by this script)"
        else
            echo "$name: stopped"
            ok=1
        fi
    done
    if ((ok == 0)); then
        echo "node: $(sinfo -h -N -o '%N %T, %c CPUs, %m MiB' 2>&1 | head -n 1)"
    fi
    return $ok
}

case ${1:-} in
    start) cmd_start ;;
    stop) cmd_stop ;;
    status) cmd_status ;;
    *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
