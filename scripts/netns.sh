#!/usr/bin/env bash
# Linux network namespaces for multi-host tests of the fcp_walker ROS 2 graph on one machine.
#
#   netns.sh up N     create bridge fcpbr0 and namespaces fcpns1 .. fcpnsN, each with loopback up and a veth
#                     (veth0 inside, fcpv<i> on the bridge) with address $FCPNS_NET.<i>/24 (default 10.213.7.<i>)
#                     and a multicast route, static ARP entries between all of them (FCPNS_STATIC_ARP=0: none);
#                     idempotent (existing, complete namespaces are kept).
#   netns.sh down     remove every fcpns* namespace, every fcpv* veth and the bridge; idempotent.
#   netns.sh status   list what exists.
#   netns.sh addr I   print the address of namespace fcpnsI.
#
# The bridge has no address in the root namespace and no route leads to it, so traffic between the namespaces
# never leaves them (nothing goes to the real network). Needs root and iproute2 (`ip`).
set -euo pipefail

NET="${FCPNS_NET:-10.213.7}"        # first three octets of a private /24, used only inside these namespaces
BR="fcpbr0"
PREFIX="fcpns"
MAXN=250

die() { echo "netns.sh: $*" >&2; exit 1; }

need() {
    command -v ip >/dev/null 2>&1 || die "'ip' (iproute2) not found: apt-get install iproute2"
    [ "$(id -u)" = 0 ] || die "must run as root (network namespaces need CAP_NET_ADMIN); you are uid $(id -u)"
    [[ "$NET" =~ ^[0-9]+\.[0-9]+\.[0-9]+$ ]] || die "FCPNS_NET='$NET' is not three octets like 10.213.7"
}

ns_exists() { ip netns list 2>/dev/null | awk '{print $1}' | grep -qx "$1"; }

ns_ok() {   # namespace $1 with index $2 complete: veth0 up with its address, lo up
    local ns=$1 i=$2
    ns_exists "$ns" || return 1
    ip -n "$ns" -4 addr show dev veth0 2>/dev/null | grep -q "inet $NET.$i/24" || return 1
    ip -n "$ns" link show dev lo 2>/dev/null | grep -q "UP" || return 1
    ip link show "fcpv$i" 2>/dev/null | grep -q "master $BR" || return 1
}

up() {
    local n=${1:-}
    [[ "$n" =~ ^[0-9]+$ ]] && [ "$n" -ge 1 ] && [ "$n" -le $MAXN ] || die "usage: netns.sh up N   (N = 1 .. $MAXN)"
    if ! ip link show "$BR" >/dev/null 2>&1; then
        ip link add name "$BR" type bridge || die "cannot create bridge $BR (is the bridge module available?)"
    fi
    ip link set "$BR" up
    # Frames between bridge ports must not be dropped by iptables (br_netfilter), if that module is loaded.
    if [ -w /proc/sys/net/bridge/bridge-nf-call-iptables ]; then
        echo 0 > /proc/sys/net/bridge/bridge-nf-call-iptables || true
    fi
    local i ns
    for i in $(seq 1 "$n"); do
        ns="$PREFIX$i"
        if ns_ok "$ns" "$i"; then continue; fi
        ip netns del "$ns" 2>/dev/null || true
        ip link del "fcpv$i" 2>/dev/null || true
        ip netns add "$ns"
        ip link add "fcpv$i" type veth peer name veth0 netns "$ns"
        ip link set "fcpv$i" master "$BR"
        ip link set "fcpv$i" up
        ip -n "$ns" link set lo up
        ip -n "$ns" addr add "$NET.$i/24" dev veth0
        ip -n "$ns" link set veth0 up
        # DDS multicast discovery (239.255.0.1) needs a route; keep it on the veth, i.e. inside the bridge.
        ip -n "$ns" route replace 224.0.0.0/4 dev veth0
    done
    # Static neighbour (ARP) entries between all namespaces, so that first contact never waits for ARP
    # (measured: no clear effect on DDS discovery times, which are bimodal either way; kept for determinism).
    # FCPNS_STATIC_ARP=0 keeps dynamic ARP (closer to a fresh real LAN).
    if [ "${FCPNS_STATIC_ARP:-1}" = 1 ]; then
        local j mac
        for j in $(seq 1 "$n"); do
            mac=$(ip -n "$PREFIX$j" -br link show dev veth0 | awk '{print $3}')
            for i in $(seq 1 "$n"); do
                [ "$i" = "$j" ] && continue
                ip -n "$PREFIX$i" neigh replace "$NET.$j" lladdr "$mac" dev veth0 nud permanent
            done
        done
    fi
    echo "netns.sh: up: $n namespace(s) ${PREFIX}1..${PREFIX}$n on $BR, $NET.1 .. $NET.$n/24"
}

down() {
    local ns l
    for ns in $(ip netns list 2>/dev/null | awk '{print $1}' | grep -E "^$PREFIX[0-9]+$" || true); do
        ip netns pids "$ns" 2>/dev/null | xargs -r kill -KILL 2>/dev/null || true
        ip netns del "$ns" || die "cannot delete namespace $ns"
    done
    for l in $(ip -o link show 2>/dev/null | awk -F': ' '{print $2}' | cut -d@ -f1 | grep -E '^fcpv[0-9]+$' || true); do
        ip link del "$l" 2>/dev/null || true
    done
    if ip link show "$BR" >/dev/null 2>&1; then ip link del "$BR"; fi
    echo "netns.sh: down: no ${PREFIX}* namespace, fcpv* link or $BR left"
}

status() {
    ip netns list 2>/dev/null | grep -E "^$PREFIX[0-9]+" || echo "(no $PREFIX* namespaces)"
    ip -br link show "$BR" 2>/dev/null || echo "(no bridge $BR)"
}

need
case "${1:-}" in
    up) up "${2:-}" ;;
    down) down ;;
    status) status ;;
    addr) [[ "${2:-}" =~ ^[0-9]+$ ]] || die "usage: netns.sh addr I"; echo "$NET.$2" ;;
    *) die "usage: netns.sh up N | down | status | addr I" ;;
esac
