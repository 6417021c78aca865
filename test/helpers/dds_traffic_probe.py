"""Count DDS packets on every non-loopback interface while two rclpy processes talk.

    python dds_traffic_probe.py --duration S [--pub-apply] [--sub-apply] [--sub-env child]

Opens one ``AF_PACKET`` socket per interface other than ``lo`` (needs root or
CAP_NET_RAW), starts ``dds_pubsub.py pub`` and ``sub`` with this process's
environment, captures until both have ended and prints one JSON object:

- ``interfaces``: per interface, ``frames`` (all), ``rtps_out`` (RTPS frames
  sent from this machine: outgoing, or incoming with one of our source
  addresses, e.g. looped multicast), ``rtps_foreign`` (RTPS from other hosts),
  ``igmp_dds_out`` (IGMP reports naming 239.255.0.1, i.e. a DDS multicast
  join);
- ``rtps_out`` and ``igmp_dds_out``: totals; ``received``: messages the
  subscriber got; ``returncodes``.

Exit code 77 (with a reason on stderr) if packet capture is not permitted.
"""

import argparse
import errno
import fcntl
import json
import select
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

ETH_P_ALL = 0x0003
PACKET_OUTGOING = 4
SIOCGIFADDR = 0x8915
DDS_MULTICAST_GROUP = socket.inet_aton("239.255.0.1")  # Fast DDS discovery group
HERE = Path(__file__).resolve().parent


def interfaces() -> list[str]:
    """Names of the interfaces of this network namespace, except ``lo``."""
    return sorted(name for _, name in socket.if_nameindex() if name != "lo")


def local_addresses(names: list[str]) -> set[bytes]:
    """Packed IPv4 and IPv6 addresses assigned to this namespace's interfaces."""
    addrs: set[bytes] = set()
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for name in names:
        try:
            req = struct.pack("256s", name.encode()[:15])
            addrs.add(fcntl.ioctl(probe.fileno(), SIOCGIFADDR, req)[20:24])
        except OSError:
            pass
    probe.close()
    try:
        for line in Path("/proc/net/if_inet6").read_text().splitlines():
            addrs.add(bytes.fromhex(line.split()[0]))
    except OSError:
        pass
    return addrs


def classify(frame: bytes) -> tuple[str, bytes]:
    """Return (kind, source address): kind is 'rtps', 'igmp_dds' or 'other'."""
    if len(frame) < 14:
        return "other", b""
    ethertype = struct.unpack("!H", frame[12:14])[0]
    offset = 14
    if ethertype == 0x8100 and len(frame) >= 18:  # 802.1Q tag
        ethertype = struct.unpack("!H", frame[16:18])[0]
        offset = 18
    ip = frame[offset:]
    if ethertype == 0x0800 and len(ip) >= 20:
        ihl = (ip[0] & 0x0F) * 4
        proto, src = ip[9], ip[12:16]
        payload = ip[ihl:]
        if proto == 17 and payload[8:12] == b"RTPS":
            return "rtps", src
        if proto == 2 and DDS_MULTICAST_GROUP in payload:
            return "igmp_dds", src
        return "other", src
    if ethertype == 0x86DD and len(ip) >= 40:
        next_header, src = ip[6], ip[8:24]
        payload = ip[40:]
        if next_header == 17 and payload[8:12] == b"RTPS":
            return "rtps", src
        return "other", src
    return "other", b""


def open_sockets(names: list[str]) -> dict[socket.socket, str]:
    sockets = {}
    for name in names:
        sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.ntohs(ETH_P_ALL))
        sock.bind((name, 0))
        sock.setblocking(False)
        sockets[sock] = name
    return sockets


def drain(sock: socket.socket, entry: dict, ours: set[bytes]) -> None:
    """Read every queued frame of ``sock`` and count it into ``entry`` (one interface's stats)."""
    while True:
        try:
            frame, addr = sock.recvfrom(65535)
        except BlockingIOError:
            return
        except OSError as exc:  # an interface that is down reports ENETDOWN
            if exc.errno != errno.ENETDOWN:
                raise
            return
        entry["frames"] += 1
        kind, src = classify(frame)
        mine = addr[2] == PACKET_OUTGOING or src in ours
        if kind == "rtps":
            entry["rtps_out" if mine else "rtps_foreign"] += 1
        elif kind == "igmp_dds" and mine:
            entry["igmp_dds_out"] += 1


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--duration", type=float, default=4.0)
    parser.add_argument("--pub-apply", action="store_true")
    parser.add_argument("--sub-apply", action="store_true")
    parser.add_argument("--sub-env", choices=["inherit", "child"], default="inherit",
                        help="child: start the subscriber with dds.child_environment()")
    args = parser.parse_args()

    names = interfaces()
    try:
        sockets = open_sockets(names)
    except PermissionError as exc:
        print(f"packet capture not permitted: {exc}", file=sys.stderr)
        return 77
    ours = local_addresses(names)
    stats = {n: {"frames": 0, "rtps_out": 0, "rtps_foreign": 0, "igmp_dds_out": 0} for n in names}

    script = str(HERE / "dds_pubsub.py")
    children = []
    sub_env = None
    if args.sub_env == "child":
        from quad_gpebo_control.ros.dds import child_environment

        sub_env = child_environment()
    for role, apply, env in (("sub", args.sub_apply, sub_env), ("pub", args.pub_apply, None)):
        cmd = [sys.executable, script, role, "--duration", str(args.duration)]
        if apply:
            cmd.append("--apply-defaults")
        children.append(subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env))

    deadline = time.monotonic() + args.duration + 30.0
    tail_end = None
    while True:
        now = time.monotonic()
        if tail_end is None and all(c.poll() is not None for c in children):
            tail_end = now + 0.3  # catch the last frames in flight
        if (tail_end is not None and now > tail_end) or now > deadline:
            break
        readable, _, _ = select.select(list(sockets), [], [], 0.05)
        for sock in readable:
            drain(sock, stats[sockets[sock]], ours)
    for child in children:
        if child.poll() is None:
            child.kill()
    outputs = [c.communicate()[0] for c in children]
    received = -1
    for line in outputs[0].splitlines():
        if line.startswith("{"):
            received = json.loads(line)["received"]
    result = {
        "interfaces": stats,
        "rtps_out": sum(s["rtps_out"] for s in stats.values()),
        "igmp_dds_out": sum(s["igmp_dds_out"] for s in stats.values()),
        "received": received,
        "returncodes": [c.returncode for c in children],
    }
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
