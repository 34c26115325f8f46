#!/usr/bin/env bash
# A single-node SLURM cluster on this machine, for tests/slurm (docs/grids.md, "A SLURM cluster here").
#
#   bash .ci/slurm/cluster.sh start    # install if missing (Debian, as root), configure, start, wait until it answers
#   bash .ci/slurm/cluster.sh status   # the daemons and the node
#   bash .ci/slurm/cluster.sh stop     # stop the daemons this script started
#
# Debian's slurm-wlm, slurmdbd, munge and mariadb-server; slurmctld + slurmd on localhost with
# select/cons_tres, proctrack/linuxproc, task/none (no cgroups in a container) and job accounting
# through slurmdbd into MariaDB. The configs are slurm.conf.in and slurmdbd.conf.in beside this
# script, rendered into /etc/slurm with the node's real CPUs and memory (`slurmd -C`).
set -euo pipefail

HERE="$(cd "$(dirname "$0")" && pwd)"
PACKAGES=(slurm-wlm slurmdbd munge mariadb-server)
DAEMONS=(slurmdbd slurmctld slurmd)

log() { echo "[slurm-cluster] $*" >&2; }

install_packages() {
    if command -v slurmctld >/dev/null && command -v slurmdbd >/dev/null && command -v munged >/dev/null \
        && command -v mariadbd >/dev/null; then
        return
    fi
    [ "$(id -u)" = 0 ] || { log "installing ${PACKAGES[*]} needs root"; exit 1; }
    log "installing ${PACKAGES[*]}"
    apt-get update -q
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${PACKAGES[@]}"
}

configure() {
    local node
    node="$(slurmd -C | head -n 1 | sed -E 's/^NodeName=[^ ]+/NodeName=localhost NodeAddr=127.0.0.1/')"
    mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
    sed "s|@NODE@|${node}|" "$HERE/slurm.conf.in" >/etc/slurm/slurm.conf
    install -m 600 "$HERE/slurmdbd.conf.in" /etc/slurm/slurmdbd.conf  # slurmdbd refuses a readable one
    log "node: ${node}"
}

running() {  # whether the daemon whose pid file is /run/$1.pid is alive
    [ -f "/run/$1.pid" ] && kill -0 "$(cat "/run/$1.pid")" 2>/dev/null
}

wait_for() {  # wait_for SECONDS DESCRIPTION COMMAND...: retry COMMAND once a second
    local seconds=$1 what=$2
    shift 2
    for _ in $(seq "$seconds"); do
        if "$@" >/dev/null 2>&1; then return; fi
        sleep 1
    done
    log "timed out waiting for ${what}"
    tail -n 20 /var/log/slurm/*.log >&2 || true
    exit 1
}

node_ready() {
    local state
    state="$(sinfo --noheader --nodes=localhost --format=%T)"
    [ "$state" = idle ] || [ "$state" = mixed ] || [ "$state" = allocated ]
}

start() {
    install_packages
    configure
    service munge start >/dev/null
    wait_for 30 munge munge -n
    service mariadb start >/dev/null
    wait_for 60 mariadb mariadb-admin ping
    mariadb -e "CREATE DATABASE IF NOT EXISTS slurm_acct_db"
    running slurmdbd || slurmdbd
    wait_for 60 slurmdbd sacctmgr --noheader list cluster
    running slurmctld || slurmctld
    wait_for 60 slurmctld scontrol ping
    # slurmctld registers its cluster with slurmdbd; accounting answers once it has
    wait_for 60 "the cluster in the accounting database" bash -c 'sacctmgr --noheader --parsable2 list cluster | grep -q "^esr|"'
    running slurmd || slurmd -N localhost
    wait_for 60 "the node" node_ready
    timeout 60 srun --nodes=1 --ntasks=1 --time=1 true
    log "up: $(sinfo --noheader --format='%P %D %T %c CPUs %m MB')"
}

stop() {
    scontrol shutdown >/dev/null 2>&1 || true  # slurmctld and slurmd
    for daemon in "${DAEMONS[@]}"; do
        if running "$daemon"; then kill "$(cat "/run/$daemon.pid")"; fi
        for _ in $(seq 30); do running "$daemon" || break; sleep 1; done
    done
    service mariadb stop >/dev/null 2>&1 || true
    service munge stop >/dev/null 2>&1 || true
    log "stopped"
}

status() {
    for daemon in "${DAEMONS[@]}"; do
        if running "$daemon"; then echo "$daemon: running (pid $(cat "/run/$daemon.pid"))"; else echo "$daemon: stopped"; fi
    done
    sinfo --noheader --format='%P %D %T %c CPUs %m MB' 2>/dev/null || echo "no controller answers"
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    status) status ;;
    *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
