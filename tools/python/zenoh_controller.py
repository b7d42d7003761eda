#!/usr/bin/env python3
"""Closed-loop lockstep controller for the aeroplant plant daemon over zenoh.

Uses only eclipse-zenoh and the byte layouts of proto/README.md (no Rust code): decodes State
messages (section 2.3), encodes Command messages (section 2.2), reads Info and sends Control
requests as JSON (section 4).

Control law (pitch attitude hold with pitch-rate damping on the elevator-like surfaces, the
two ruddervators of the male-uav V-tail, deflected symmetrically):

    delta = trim + k_theta * (theta - theta_ref) + k_q * q      (clipped to the surface limits)

A positive ruddervator deflection pitches the nose down in this model, hence the positive gains.

Typical use (the daemon in lockstep mode, plant id plant0, zenoh on 127.0.0.1:7447):

    python tools/python/zenoh_controller.py --connect tcp/127.0.0.1:7447 --plant-id plant0 \
        --steps 3000 --theta0 0.05

Prints one JSON object: steps done, initial / final / extreme theta and q, the last step index,
the count of commands sent and the plant's Status counters.
"""

import argparse
import json
import queue
import struct
import sys
import time

import zenoh

MAGIC, VERSION, KIND_COMMAND, KIND_STATE = 0x4C504541, 1, 1, 2
STATE_FIXED = struct.Struct("<IHHQQQQQQIIQ")  # 72 bytes, then n little-endian f64
FLAG_PAUSED, FLAG_LOCKSTEP = 0x04, 0x08


def decode_state(b: bytes) -> dict:
    """State, proto/README.md section 2.3 (checks as in section 2.4)."""
    if len(b) < 72:
        raise ValueError(f"State needs >= 72 bytes, got {len(b)}")
    magic, ver, kind, step, sim_ns, wall_ns, seq, boot, cmd_seq, flags, rsv, n = STATE_FIXED.unpack_from(b)
    if (magic, ver, kind, rsv) != (MAGIC, VERSION, KIND_STATE, 0):
        raise ValueError(f"not a v{VERSION} State: magic={magic:#x} v{ver} kind={kind} rsv={rsv}")
    if n > 256 or len(b) != 72 + 8 * n:
        raise ValueError(f"{n} values need {72 + 8 * n} bytes, got {len(b)}")
    return dict(step_index=step, sim_time_ns=sim_ns, wall_time_ns=wall_ns, seq=seq, boot_id=boot,
                cmd_seq_applied=cmd_seq, flags=flags, values=struct.unpack_from(f"<{n}d", b, 72))


def encode_command(step_index: int, seq: int, t_send_ns: int, deflections_rad) -> bytes:
    """Command, proto/README.md section 2.2."""
    n = len(deflections_rad)
    if n > 16:
        raise ValueError("at most 16 deflections")
    return struct.pack(f"<IHHQQQQ{n}d", MAGIC, VERSION, KIND_COMMAND, step_index, seq, t_send_ns, n,
                       *deflections_rad)


class Plant:
    """The zenoh end of one plant: states in a queue, commands out, Info / Control / Status."""

    def __init__(self, plant_id: str, mode: str, connect, timeout: float):
        self.timeout = timeout
        self.key = f"aeroplant/{plant_id}"
        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps(mode))
        conf.insert_json5("connect/endpoints", json.dumps(connect))
        conf.insert_json5("listen/endpoints", "[]")
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/gossip/enabled", "false")
        deadline = time.monotonic() + timeout
        while True:  # a client fails at once if the plant is not listening yet
            try:
                self.session = zenoh.open(conf)
                break
            except zenoh.ZError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        self.states: "queue.Queue[dict]" = queue.Queue()
        self.statuses: "queue.Queue[dict]" = queue.Queue()
        self.bad_states = 0

        def on_state(sample):
            try:
                self.states.put(decode_state(sample.payload.to_bytes()))
            except ValueError:
                self.bad_states += 1

        def on_status(sample):
            try:
                self.statuses.put(json.loads(sample.payload.to_bytes()))
            except ValueError:
                pass

        self._subs = [self.session.declare_subscriber(f"{self.key}/state", on_state),
                      self.session.declare_subscriber(f"{self.key}/status", on_status)]
        self.cmd = self.session.declare_publisher(f"{self.key}/command", priority=zenoh.Priority.REAL_TIME,
                                                  express=True, congestion_control=zenoh.CongestionControl.BLOCK)
        self.wait_alive(deadline)

    def wait_alive(self, deadline: float):
        while True:
            alive = any(r.ok is not None for r in self.session.liveliness().get(f"{self.key}/alive", timeout=0.5))
            if alive and self.cmd.matching_status.matching:
                return
            if time.monotonic() > deadline:
                raise TimeoutError("the plant's liveliness token did not appear")
            time.sleep(0.02)

    def get_json(self, leaf: str, payload: bytes = None) -> dict:
        replies = self.session.get(f"{self.key}/{leaf}", payload=payload, timeout=self.timeout)
        for r in replies:
            if r.ok is not None:
                return json.loads(r.ok.payload.to_bytes())
            raise RuntimeError(f"{leaf}: error reply {r.err.payload.to_bytes()!r}")
        raise TimeoutError(f"no reply from {self.key}/{leaf}")

    def info(self) -> dict:
        return self.get_json("info")

    def control(self, req: dict) -> dict:
        return self.get_json("control", json.dumps(req).encode())

    def status(self) -> dict:
        while not self.statuses.empty():
            self.statuses.get_nowait()
        return self.statuses.get(timeout=self.timeout)

    def next_state(self, timeout: float) -> dict:
        return self.states.get(timeout=timeout)

    def latest_state(self) -> dict:
        s = self.next_state(self.timeout)
        while not self.states.empty():
            s = self.states.get_nowait()
        return s

    def send(self, step: int, seq: int, deflections):
        self.cmd.put(encode_command(step, seq, time.monotonic_ns(), deflections))

    def close(self):
        self.session.close()


def run(args) -> dict:
    p = Plant(args.plant_id, args.mode, args.connect, args.timeout)
    info = p.info()
    if info["protocol_version"] != VERSION:
        raise RuntimeError(f"plant speaks protocol v{info['protocol_version']}, this client v{VERSION}")
    outputs = [o["name"] for o in info["outputs"]]
    surfaces = info["surfaces"]
    i_theta, i_q = outputs.index("theta"), outputs.index("q")
    pitch = [i for i, s in enumerate(surfaces) if s["name"].startswith(("ruddervator", "elevator"))]
    if not pitch:
        raise RuntimeError(f"no elevator-like surface among {[s['name'] for s in surfaces]}")

    if args.theta0 != 0.0:
        for req in ({"op": "set_initial_condition", "values": [["theta", args.theta0]]}, {"op": "reset"}):
            r = p.control(req)
            if not r["ok"]:
                raise RuntimeError(f"{req['op']} refused: {r['reason']}")
        # The post-reset state: step 0 with the initial condition applied. A step-0 state
        # published before the reset can still be in flight (zenoh keeps no history to compare
        # seq against), so the initial condition itself identifies the right one.
        s = p.next_state(args.timeout)
        while not (s["step_index"] == 0 and abs(s["values"][i_theta] - args.theta0) < 1e-12):
            s = p.next_state(args.timeout)
    else:
        s = p.latest_state()
    if not s["flags"] & FLAG_LOCKSTEP:
        raise RuntimeError("the plant is not in lockstep mode")

    seq = s["cmd_seq_applied"] + 1  # continue after whoever commanded the plant before
    theta_first, thetas, qs = s["values"][i_theta], [], []
    sent, start_step = 0, s["step_index"]
    trim = [0.0] * len(surfaces)
    for _ in range(args.steps):
        th, q = s["values"][i_theta], s["values"][i_q]
        u = list(trim)
        for i in pitch:
            d = trim[i] + args.k_theta * (th - args.theta_ref) + args.k_q * q
            u[i] = min(max(d, surfaces[i]["min_rad"]), surfaces[i]["max_rad"])
        k = s["step_index"]
        p.send(k, seq, u)
        sent += 1
        seq += 1
        while True:  # the state of step k + 1 (re-published states of step k are skipped)
            n = p.next_state(args.timeout)
            if n["boot_id"] != s["boot_id"]:
                raise RuntimeError("the plant restarted")
            if n["step_index"] == k + 1:
                s = n
                break
            if n["step_index"] > k + 1:
                raise RuntimeError(f"expected step {k + 1}, got {n['step_index']}")
        thetas.append(s["values"][i_theta])
        qs.append(s["values"][i_q])

    status = p.status()
    tail = thetas[-max(1, len(thetas) // 10):]
    summary = dict(
        transport="zenoh", plant_id=info["plant_id"], model_hash=info["model_hash"], steps=len(thetas),
        commands_sent=sent, first_step=start_step, last_step=s["step_index"],
        sim_time_s=s["sim_time_ns"] * 1e-9, cmd_seq_applied=s["cmd_seq_applied"],
        theta_initial=theta_first, theta_final=thetas[-1] if thetas else theta_first,
        theta_max_abs=max((abs(t) for t in thetas), default=abs(theta_first)),
        theta_tail_max_abs=max((abs(t - args.theta_ref) for t in tail), default=0.0),
        q_final=qs[-1] if qs else 0.0, q_max_abs=max((abs(x) for x in qs), default=0.0),
        bad_states=p.bad_states, counters=status["counters"],
    )
    p.close()
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--plant-id", default="plant0")
    ap.add_argument("--connect", action="append", default=None, help="zenoh endpoint (repeatable)")
    ap.add_argument("--mode", default="client", choices=["client", "peer"])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--theta0", type=float, default=0.05, help="initial pitch attitude (rad) set via reset")
    ap.add_argument("--theta-ref", type=float, default=0.0)
    ap.add_argument("--k-theta", type=float, default=1.0, help="rad of deflection per rad of theta error")
    ap.add_argument("--k-q", type=float, default=0.3, help="rad of deflection per rad/s of pitch rate")
    ap.add_argument("--timeout", type=float, default=10.0)
    args = ap.parse_args(argv)
    args.connect = args.connect or ["tcp/127.0.0.1:7447"]
    print(json.dumps(run(args)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
