#!/bin/sh
# Start a one-node Slurm cluster on this machine for the `slurm` tests (tests/test_slurm.py):
# munged, slurmctld and slurmd run directly (no systemd), as root, with their configuration,
# state, spool, logs, pid files and munge socket in one folder, $RAREFIED_SLURM_DIR
# (default /tmp/rarefied-slurm). The node is this host (hostname -s) with 2 CPUs.
#
# Idempotent: if the cluster of that folder is up (scontrol ping answers, the node is idle
# or busy) it does nothing. Prints "started" or "already up" and, last, the line
# SLURM_CONF=<folder>/slurm.conf that Slurm's commands (sbatch, squeue, sinfo) need.
# If a daemon does not start: the reason and the tail of its log on stderr, exit status 1.
# tests/slurm/stop.sh stops what this started.
set -eu
DIR=${RAREFIED_SLURM_DIR:-/tmp/rarefied-slurm}
CPUS=${RAREFIED_SLURM_CPUS:-2}
export SLURM_CONF="$DIR/slurm.conf"
NODE=$(hostname -s)

fail() {  # fail WHAT LOG: the reason, the tail of the log, exit 1
    echo "error: tests/slurm/start.sh: $1" >&2
    if [ -n "${2:-}" ] && [ -f "$2" ]; then
        echo "--- last lines of $2:" >&2
        tail -n 15 "$2" >&2
    fi
    exit 1
}

for cmd in munged mungekey slurmctld slurmd sinfo scontrol sbatch; do
    command -v "$cmd" >/dev/null 2>&1 || PATH="$PATH:/usr/sbin:/sbin"
    command -v "$cmd" >/dev/null 2>&1 || fail "$cmd not found: install the Debian packages slurm-wlm and munge (make setup does, from system-packages.txt)"
done
[ "$(id -u)" -eq 0 ] || fail "needs root: the daemons run as root here (SlurmUser=root)"

node_ready() {  # the node answers and takes jobs
    state=$(sinfo -h -N -n "$NODE" -o '%t' 2>/dev/null | head -n 1)
    case "$state" in idle*|mix*|alloc*|comp*) return 0 ;; *) return 1 ;; esac
}

alive() {  # alive PIDFILE
    [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null
}

if alive "$DIR/munged.pid" && alive "$DIR/slurmctld.pid" && alive "$DIR/slurmd.pid" \
        && scontrol ping 2>/dev/null | grep -q UP && node_ready; then
    echo "already up: node $NODE, $DIR"
    echo "SLURM_CONF=$SLURM_CONF"
    exit 0
fi

mkdir -p "$DIR/munge" "$DIR/state" "$DIR/spool"
chmod 0700 "$DIR/munge"
# memory Slurm may hand out: half of this machine's, at most 8 GB
mem_kb=$(awk '/^MemTotal:/ {print $2}' /proc/meminfo)
mem_mb=$((mem_kb / 2048))
[ "$mem_mb" -gt 8192 ] && mem_mb=8192

cat > "$SLURM_CONF" <<CONF
# written by tests/slurm/start.sh: a one-node cluster for the project's slurm tests
ClusterName=rarefied
SlurmctldHost=$NODE(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$DIR/munge/munge.socket.2
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/slurmctld.log
SlurmdLogFile=$DIR/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SlurmdParameters=config_overrides
ReturnToService=2
SlurmdTimeout=60
InactiveLimit=0
KillWait=5
MinJobAge=300
NodeName=$NODE NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
CONF

# munge: a key of our own, then the daemon on our own socket
[ -s "$DIR/munge/munge.key" ] || mungekey --create --keyfile="$DIR/munge/munge.key" \
    || fail "mungekey could not create $DIR/munge/munge.key"
chmod 0600 "$DIR/munge/munge.key"
if ! alive "$DIR/munged.pid"; then
    munged --force --socket="$DIR/munge/munge.socket.2" --key-file="$DIR/munge/munge.key" \
        --pid-file="$DIR/munged.pid" --log-file="$DIR/munged.log" \
        --seed-file="$DIR/munge/munged.seed" >>"$DIR/munged.log" 2>&1 \
        || fail "munged did not start" "$DIR/munged.log"
fi

wait_for() {  # wait_for SECONDS COMMAND...: true once COMMAND succeeds
    n=$(( $1 * 5 )); shift
    while [ "$n" -gt 0 ]; do
        "$@" && return 0
        sleep 0.2; n=$((n - 1))
    done
    return 1
}
wait_for 10 alive "$DIR/munged.pid" || fail "munged did not start" "$DIR/munged.log"

if ! alive "$DIR/slurmctld.pid"; then
    slurmctld -c -i >>"$DIR/slurmctld.log" 2>&1 || fail "slurmctld did not start" "$DIR/slurmctld.log"
fi
ping_up() { scontrol ping 2>/dev/null | grep -q UP; }
wait_for 30 ping_up || fail "slurmctld does not answer (scontrol ping)" "$DIR/slurmctld.log"

if ! alive "$DIR/slurmd.pid"; then
    slurmd >>"$DIR/slurmd.log" 2>&1 || fail "slurmd did not start" "$DIR/slurmd.log"
fi
wait_for 10 alive "$DIR/slurmd.pid" || fail "slurmd did not start" "$DIR/slurmd.log"
if ! wait_for 30 node_ready; then
    # a node left down or drained by an earlier run: back to service
    scontrol update nodename="$NODE" state=resume >/dev/null 2>&1 || true
    wait_for 15 node_ready || fail "node $NODE is not idle in sinfo ($(sinfo -h -N -o '%N %t %E' 2>&1))" "$DIR/slurmd.log"
fi
echo "started: node $NODE, $CPUS CPUs, $mem_mb MB, partition debug, $DIR"
echo "SLURM_CONF=$SLURM_CONF"
