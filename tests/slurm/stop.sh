#!/bin/sh
# Stop the one-node Slurm cluster of tests/slurm/start.sh ($RAREFIED_SLURM_DIR, default
# /tmp/rarefied-slurm): slurmd, slurmctld and munged, each by the pid in its pid file, and
# wait until they are gone. The folder (configuration, state, logs) stays for a look.
set -u
DIR=${RAREFIED_SLURM_DIR:-/tmp/rarefied-slurm}
status=0
for daemon in slurmd slurmctld munged; do
    pidfile="$DIR/$daemon.pid"
    [ -s "$pidfile" ] || continue
    pid=$(cat "$pidfile")
    if kill -0 "$pid" 2>/dev/null; then
        kill -TERM "$pid"
        n=50
        while kill -0 "$pid" 2>/dev/null && [ "$n" -gt 0 ]; do sleep 0.2; n=$((n - 1)); done
        if kill -0 "$pid" 2>/dev/null; then
            kill -KILL "$pid" 2>/dev/null
            echo "$daemon (pid $pid) did not stop on SIGTERM: killed" >&2
        fi
    fi
    rm -f "$pidfile"
done
echo "stopped: $DIR"
exit $status
