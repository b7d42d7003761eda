#!/usr/bin/env python3
"""What the Foxglove bridge costs next to a running plant.

Runs the release daemon free-running at RATE Hz (default 1 kHz) for SECONDS, four times:
alone; with `aeroplant foxglove` and no Foxglove client (the bridge's zenoh subscription only);
with the bridge and a Foxglove client subscribed to every channel
(tools/python/foxglove_client.py); alone again. For each run it prints the daemon's CPU (utime +
stime from /proc, as a share of one core), its lateness percentiles and deadline misses from the
plant's own Status (fetched over zenoh at the end of the run), and with the bridge: the bridge's
CPU and the client's CPU and the state rate the client received.

Use (from the repository root, after `cargo build --release --bin aeroplant` and
`bash tools/python/setup.sh`):

    tools/python/.venv/bin/python tools/foxglove/cpu_cost.py [--rate 1000] [--seconds 20]

Name the machine and its load when quoting the table.
"""

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools" / "python"))
import zenoh_controller  # noqa: E402

BIN = ROOT / "target" / "release" / "aeroplant"
PY = sys.executable
TICKS = os.sysconf("SC_CLK_TCK")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_s(pid: int) -> float:
    """utime + stime of a process, seconds."""
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / TICKS


def wait_line(proc, needle: str, timeout: float) -> str:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        line = proc.stdout.readline()
        if not line:
            if proc.poll() is not None:
                break
            continue
        if needle in line:
            return line.strip()
    raise SystemExit(f"cpu_cost: no '{needle}' line from {proc.args[:2]} within {timeout} s")


def one_run(tag: str, rate: int, seconds: float, with_bridge: bool, with_client: bool = True) -> dict:
    tag = "".join(ch if ch.isalnum() else "_" for ch in tag)
    plant_id = f"cost-{tag}-{os.getpid()}"
    zport = free_port()
    endpoint = f"tcp/127.0.0.1:{zport}"
    d = subprocess.Popen(
        [str(BIN), "run", "--plant-id", plant_id, "--mode", "free_running", "--rate", str(rate),
         "--zenoh-listen", endpoint, "--iox2-prefix", f"cost_{tag}_{os.getpid()}_"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    procs = [d]
    try:
        wait_line(d, "aeroplant: ready", 600)
        bridge = client = None
        if with_bridge:
            wport = free_port()
            bridge = subprocess.Popen(
                [str(BIN), "foxglove", "--plant-id", plant_id, "--zenoh-connect", endpoint,
                 "--port", str(wport)],
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
            procs.append(bridge)
            wait_line(bridge, "foxglove: ws://", 30)
        if with_bridge and with_client:
            client = subprocess.Popen(
                [PY, str(ROOT / "tools/python/foxglove_client.py"), "--url", f"ws://127.0.0.1:{wport}",
                 "--duration", str(seconds), "--counts-only"],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            procs.append(client)
        time.sleep(1.0)  # settle (the client connects and subscribes)
        c0 = {p.pid: cpu_s(p.pid) for p in procs}
        t0 = time.monotonic()
        time.sleep(seconds - 1.5 if client else seconds)
        c1 = {p.pid: cpu_s(p.pid) for p in procs if p.poll() is None}
        wall = time.monotonic() - t0
        z = zenoh_controller.Plant(plant_id, "client", [endpoint], 10.0)
        status = z.status()
        z.close()
        out = {
            "run": tag,
            "daemon_cpu": (c1[d.pid] - c0[d.pid]) / wall,
            "timing": status["timing"],
            "steps": status["step_index"],
        }
        if bridge:
            out["bridge_cpu"] = (c1[bridge.pid] - c0[bridge.pid]) / wall
        if client:
            out["client_cpu"] = (c1.get(client.pid, c0[client.pid]) - c0[client.pid]) / wall
            cout, cerr = client.communicate(timeout=60)
            if client.returncode != 0:
                raise SystemExit(f"cpu_cost: foxglove client exit {client.returncode}: {cerr.strip()[-400:]}")
            rep = json.loads(cout)
            out["client_state_rate_hz"] = rep["receive_rate_hz"].get("/aeroplant/state")
            out["client_messages"] = sum(rep["counts"].values())
        return out
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rate", type=int, default=1000, help="plant rate, Hz")
    ap.add_argument("--seconds", type=float, default=20.0, help="length of each run")
    args = ap.parse_args()
    if not BIN.exists():
        raise SystemExit(f"cpu_cost: {BIN} missing: cargo build --release --bin aeroplant")
    rows = [one_run("alone1", args.rate, args.seconds, False),
            one_run("bridge, no client", args.rate, args.seconds, True, with_client=False),
            one_run("bridge + client", args.rate, args.seconds, True),
            one_run("alone2", args.rate, args.seconds, False)]
    names = ["alone", "bridge, no client", "bridge + client", "alone"]
    print(f"plant {args.rate} Hz free-running, {args.seconds:.0f} s per run, CPU as a share of one core")
    print("| run | daemon CPU | lateness p50 / p99 / p99.9 / max (µs) | misses | bridge CPU | client CPU | client state rate |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        t = r["timing"]
        lat = " / ".join(f"{t[k] / 1e3:.0f}" for k in
                         ("lateness_p50_ns", "lateness_p99_ns", "lateness_p999_ns", "lateness_max_ns"))
        b = f"{r['bridge_cpu'] * 100:.1f} %" if "bridge_cpu" in r else "-"
        c = f"{r['client_cpu'] * 100:.1f} %" if "client_cpu" in r else "-"
        rate = f"{r['client_state_rate_hz']:.0f} Hz" if r.get("client_state_rate_hz") else "-"
        print(f"| {names[rows.index(r)]} | {r['daemon_cpu'] * 100:.1f} % | {lat} | {t['deadline_misses']} of {r['steps']} "
              f"| {b} | {c} | {rate} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
