#!/usr/bin/env bash
# Proves that with the default config not one DDS packet leaves loopback. Inside a private network
# namespace, a veth pair gives the run a second interface (10.99.0.1/24, multicast on, the
# 224.0.0.0/4 route: what a user's LAN offers); tcpdump watches the far end while a run and the
# ROS CLI tools talk. A multicast datagram sent on purpose first proves the capture sees traffic.
# The pair reaches nothing outside the namespace.   usage: no_leak.sh LIFELONG_BINARY (as root)
set -euo pipefail
bin=$1
if [ "${LIFELONG_IN_NETNS:-}" != 1 ]; then
  exec unshare -n env LIFELONG_IN_NETNS=1 bash "$0" "$@"
fi
command -v tcpdump >/dev/null || { echo "no_leak: tcpdump is missing (apt-get install tcpdump)"; exit 1; }
work=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$work"' EXIT
ip link set lo up
ip link add v0 type veth peer name v1
sysctl -qw net.ipv6.conf.all.disable_ipv6=1 net.ipv6.conf.default.disable_ipv6=1
ip addr add 10.99.0.1/24 dev v0
ip link set v0 up multicast on
ip link set v1 up
ip route add 224.0.0.0/4 dev v0
tcpdump -i v1 -n -U -w "$work/capture.pcap" 'ip and udp' 2>"$work/tcpdump.log" &
tcpdump_pid=$!
sleep 1

# The control: one datagram to the DDS discovery group, sent out of v0 on purpose.
python3 - <<'PY'
import socket
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("10.99.0.1"))
s.sendto(b"control", ("239.255.0.1", 7400))
PY

export RUST_LOG=warn,rustdds=off
"$bin" run jbw_reward_inversion_abrupt_1e5 --algo random --steps 300000 --out "$work/runs" --ns /leak/seed1 > "$work/run.log" 2>&1 &
run_pid=$!
sleep 1
"$bin" echo shifts --ns /leak/seed1 --count 1 --timeout 30 > "$work/echo.log" 2>&1 || { echo "no_leak: echo failed"; cat "$work/echo.log"; exit 1; }
"$bin" inject colour_swap --ns /leak/seed1 --duration 1000 > "$work/inject.log" 2>&1 || { echo "no_leak: inject failed"; cat "$work/inject.log"; exit 1; }
wait $run_pid || { echo "no_leak: the run failed"; cat "$work/run.log"; exit 1; }
sleep 1
kill -INT $tcpdump_pid; wait $tcpdump_pid || true

packets=$(tcpdump -r "$work/capture.pcap" -n 2>/dev/null)
control=$(grep -c '10.99.0.1.* > 239.255.0.1.7400: UDP, length 7' <<<"$packets" || true)
total=$(grep -c . <<<"$packets" || true)
echo "no_leak: $total UDP packet(s) on the second interface, $control of them the control"
if [ "$control" != 1 ]; then echo "no_leak: the capture did not see the control datagram: it proves nothing"; exit 1; fi
if [ "$total" != 1 ]; then echo "no_leak: DDS traffic left loopback:"; grep -v 'length 7$' <<<"$packets" | head -20; exit 1; fi

# The opposite control: a config that names the interface does use it.
cat > "$work/named.yaml" <<'YAML'
world: {kind: jellybean}
algorithm: random
total_steps: 50000
ros: {networks: [10.99.0.1], namespace: /leak/named}
YAML
tcpdump -i v1 -n -U -w "$work/named.pcap" 'ip and udp' 2>/dev/null &
tcpdump_pid=$!
sleep 1
"$bin" run "$work/named.yaml" --out "$work/runs" > "$work/named.log" 2>&1 || { echo "no_leak: the named run failed"; cat "$work/named.log"; exit 1; }
sleep 1
kill -INT $tcpdump_pid; wait $tcpdump_pid || true
named=$(tcpdump -r "$work/named.pcap" -n 2>/dev/null | grep -c '10.99.0.1' || true)
echo "no_leak: with ros.networks [10.99.0.1], $named packet(s) on that interface"
if [ "$named" = 0 ]; then echo "no_leak: a config naming the interface sent nothing there: the restriction is not what it seems"; exit 1; fi
echo "no_leak: 2 passed, 0 failed"
