#!/usr/bin/env bash
# Start a real single-node Slurm (Debian's slurmctld + slurmd + munge) on this machine, as root,
# without systemd, for lmpgran's integration tests. Stop it with tools/slurm-down.sh.
#
#   sudo tools/slurm-up.sh            # installs the packages if missing, then starts the cluster
#
# Everything the cluster writes (state, spool, logs, pid files) lives in $LMPGRAN_SLURM_DIR
# (default /var/lib/lmpgran-slurm). The config goes to /etc/slurm/slurm.conf, where sbatch and
# friends find it without SLURM_CONF; a config that this script did not write is never replaced.
set -euo pipefail

dir=${LMPGRAN_SLURM_DIR:-/var/lib/lmpgran-slurm}
conf=/etc/slurm/slurm.conf
marker="# written by lmpgran tools/slurm-up.sh"

if [ "$(id -u)" -ne 0 ]; then
    echo "slurm-up: must run as root (it installs packages and starts daemons)" >&2
    exit 1
fi

if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
   || ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
    apt-get update -q
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
        slurmctld slurmd slurm-client munge
fi

if [ -f "$conf" ] && ! grep -qF "$marker" "$conf"; then
    echo "slurm-up: $conf exists and was not written by this script; not touching it" >&2
    exit 1
fi
if [ -f "$dir/slurmctld.pid" ] && kill -0 "$(cat "$dir/slurmctld.pid")" 2>/dev/null; then
    echo "slurm-up: already running (slurmctld pid $(cat "$dir/slurmctld.pid"))"
    exit 0
fi

started=$(date +%s%N)
mkdir -p "$dir/state" "$dir/spool" "$dir/log"

# munge: the key must be owned by munge, and munged must run as munge (it refuses root), with
# its socket directory mode 0711 so that every user can reach the socket.
install -d -o munge -g munge -m 0711 /run/munge
install -d -o munge -g munge -m 0700 /var/lib/munge /var/log/munge /etc/munge
if [ ! -s /etc/munge/munge.key ]; then
    dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none
fi
chown munge:munge /etc/munge/munge.key
chmod 0400 /etc/munge/munge.key
if ! munge -n >/dev/null 2>&1; then
    setsid setpriv --reuid=munge --regid=munge --clear-groups \
        munged -F --force --key-file /etc/munge/munge.key --socket /run/munge/munge.socket.2 \
        </dev/null >"$dir/log/munged.out" 2>&1 &
    echo $! >"$dir/munged.pid"
    for _ in $(seq 50); do munge -n >/dev/null 2>&1 && break; sleep 0.1; done
    munge -n >/dev/null || { echo "slurm-up: munged did not start; see $dir/log/munged.out" >&2; exit 1; }
fi

host=$(hostname -s)
# The node's topology exactly as slurmd measures it, but with RealMemory 10% lower: a node that
# reports less memory than configured is drained.
node=$(slurmd -C | head -n 1)
memory=$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$node")
node=$(sed "s/RealMemory=[0-9]*/RealMemory=$((memory * 9 / 10))/" <<<"$node")

mkdir -p /etc/slurm
cat >"$conf" <<EOF
$marker
ClusterName=lmpgran
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.daemon.pid
SlurmdPidFile=$dir/slurmd.daemon.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
# No cgroups without systemd: track processes through /proc and bind nothing.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
# Start batch jobs at once instead of batching them for a few seconds.
SchedulerParameters=batch_sched_delay=0
# A job whose afterok can never be met is cancelled instead of pending forever.
DependencyParameters=kill_invalid_depend
ReturnToService=2
# Keep finished jobs visible to scontrol for 10 minutes.
MinJobAge=600
$node State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF

# -c: a fresh cluster every time, never jobs left over from an earlier one.
setsid slurmctld -D -c -i </dev/null >"$dir/log/slurmctld.out" 2>&1 &
echo $! >"$dir/slurmctld.pid"
setsid slurmd -D </dev/null >"$dir/log/slurmd.out" 2>&1 &
echo $! >"$dir/slurmd.pid"

for _ in $(seq 300); do
    state=$(sinfo -h -n "$host" -o %T 2>/dev/null || true)
    [ "$state" = idle ] && break
    sleep 0.1
done
if [ "$state" != idle ]; then
    echo "slurm-up: node $host is '${state:-unreachable}', not idle; see $dir/log/" >&2
    tail -n 5 "$dir/log/slurmctld.log" "$dir/log/slurmd.log" >&2 || true
    exit 1
fi
echo "slurm-up: single-node cluster up on $host ($(nproc) CPUs) in $(( ($(date +%s%N) - started) / 1000000 )) ms"
