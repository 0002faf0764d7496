#!/usr/bin/env bash
# Stop the single-node Slurm started by tools/slurm-up.sh: cancel its jobs, stop its daemons
# by their recorded PIDs, and remove the config it wrote. Logs stay in $LMPGRAN_SLURM_DIR/log.
set -uo pipefail

dir=${LMPGRAN_SLURM_DIR:-/var/lib/lmpgran-slurm}
conf=/etc/slurm/slurm.conf
marker="# written by lmpgran tools/slurm-up.sh"

if [ ! -f "$dir/slurmctld.pid" ] && [ ! -f "$dir/slurmd.pid" ] && [ ! -f "$dir/munged.pid" ]; then
    echo "slurm-down: nothing to stop (no pid files in $dir)"
    exit 0
fi

# Stopping slurmd leaves running jobs behind, so cancel them first and give them a moment.
if command -v squeue >/dev/null; then
    jobs=$(squeue -h -o %A 2>/dev/null)
    if [ -n "$jobs" ]; then
        # shellcheck disable=SC2086  # one job id per word
        scancel $jobs
        for _ in $(seq 50); do [ -z "$(squeue -h -o %A 2>/dev/null)" ] && break; sleep 0.2; done
    fi
fi

# The pid files slurm-up wrote (the *.daemon.pid ones are Slurm's own).
stop() {
    local pidfile=$dir/$1.pid pid
    [ -f "$pidfile" ] || return 0
    pid=$(cat "$pidfile")
    if kill -0 "$pid" 2>/dev/null; then
        kill "$pid"
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -0 "$pid" 2>/dev/null && kill -9 "$pid"
    fi
    rm -f "$pidfile"
}
stop slurmd
stop slurmctld
stop munged   # only if slurm-up started it

if [ -f "$conf" ] && grep -qF "$marker" "$conf"; then
    rm -f "$conf"
fi
echo "slurm-down: stopped (logs in $dir/log)"
