"""The aeroplant wire protocol in Python, written from proto/README.md alone (no Rust code).

One module for every Python client of the plant daemon: the binary State / Command messages of
the zenoh transport (`struct`, sections 2.2-2.4), the iceoryx2 shared-memory samples (`ctypes`,
section 3), the flag bits, and the lockstep pitch-hold loop the two example controllers share
(`run_pitch_hold`, transport-independent: it takes any object with `info`, `control`,
`status`, `next_state`, `latest_state` and `send`).

States are plain dicts with the fields of the protocol's State (`step_index`, `sim_time_ns`,
`wall_time_ns`, `seq`, `boot_id`, `cmd_seq_applied`, `flags`, `epoch`, `values`).
"""

import ctypes as C
import struct

VERSION = 2
MAGIC = 0x4C504541  # b"AEPL" little-endian
KIND_COMMAND, KIND_STATE = 1, 2
MAX_SURFACES, MAX_VALUES = 16, 256

# State flag bits (proto/README.md section 2.3).
FLAG_DIVERGED = 1 << 0
FLAG_WATCHDOG = 1 << 1
FLAG_PAUSED = 1 << 2
FLAG_LOCKSTEP = 1 << 3
FLAG_OVERRUN = 1 << 5
FLAG_SATURATED = 1 << 6
FLAG_BATCH = 1 << 7

STATE_FIXED = struct.Struct("<IHHQQQQQQIIQ")  # 72 bytes, then n little-endian f64
STATE_FIXED_LEN = STATE_FIXED.size


def decode_state(b: bytes) -> dict:
    """A binary State (section 2.3), with the checks of section 2.4; ValueError otherwise."""
    if len(b) < STATE_FIXED_LEN:
        raise ValueError(f"State needs >= {STATE_FIXED_LEN} bytes, got {len(b)}")
    magic, ver, kind, step, sim_ns, wall_ns, seq, boot, cmd_seq, flags, epoch, n = STATE_FIXED.unpack_from(b)
    if (magic, ver, kind) != (MAGIC, VERSION, KIND_STATE):
        raise ValueError(f"not a v{VERSION} State: magic={magic:#x} v{ver} kind={kind}")
    if n > MAX_VALUES or len(b) != STATE_FIXED_LEN + 8 * n:
        raise ValueError(f"{n} values need {STATE_FIXED_LEN + 8 * n} bytes, got {len(b)}")
    return dict(step_index=step, sim_time_ns=sim_ns, wall_time_ns=wall_ns, seq=seq, boot_id=boot,
                cmd_seq_applied=cmd_seq, flags=flags, epoch=epoch,
                values=struct.unpack_from(f"<{n}d", b, STATE_FIXED_LEN))


def encode_command(step_index: int, seq: int, t_send_ns: int, deflections_rad) -> bytes:
    """A binary Command (section 2.2)."""
    n = len(deflections_rad)
    if n > MAX_SURFACES:
        raise ValueError(f"at most {MAX_SURFACES} deflections")
    return struct.pack(f"<IHHQQQQ{n}d", MAGIC, VERSION, KIND_COMMAND, step_index, seq, t_send_ns, n,
                       *deflections_rad)


class CommandSample(C.Structure):
    """iceoryx2 command payload, section 3.1 (168 bytes)."""
    _fields_ = [("version", C.c_uint16), ("kind", C.c_uint16), ("pad0", C.c_uint32),
                ("step_index", C.c_uint64), ("seq", C.c_uint64), ("t_send_ns", C.c_uint64),
                ("len", C.c_uint32), ("pad1", C.c_uint32), ("deflections_rad", C.c_double * MAX_SURFACES)]

    @staticmethod
    def type_name() -> str:
        return f"aeroplant.CommandSample.v{VERSION}"


class StateSample(C.Structure):
    """iceoryx2 state payload, section 3.2 (2120 bytes)."""
    _fields_ = [("version", C.c_uint16), ("kind", C.c_uint16), ("pad0", C.c_uint32),
                ("step_index", C.c_uint64), ("sim_time_ns", C.c_uint64), ("wall_time_ns", C.c_uint64),
                ("seq", C.c_uint64), ("boot_id", C.c_uint64), ("cmd_seq_applied", C.c_uint64),
                ("flags", C.c_uint32), ("epoch", C.c_uint32), ("len", C.c_uint32), ("pad1", C.c_uint32),
                ("values", C.c_double * MAX_VALUES)]

    @staticmethod
    def type_name() -> str:
        return f"aeroplant.StateSample.v{VERSION}"


assert C.sizeof(CommandSample) == 168 and C.sizeof(StateSample) == 2120


def state_from_sample(p: StateSample) -> dict:
    """Copies a sample out of shared memory, after the checks of section 3; ValueError otherwise."""
    if p.version != VERSION or p.kind != KIND_STATE or p.pad0 != 0 or p.pad1 != 0 or p.len > MAX_VALUES:
        raise ValueError(f"invalid StateSample: v{p.version} kind {p.kind} pad {p.pad0}/{p.pad1} len {p.len}")
    return dict(step_index=p.step_index, sim_time_ns=p.sim_time_ns, wall_time_ns=p.wall_time_ns, seq=p.seq,
                boot_id=p.boot_id, cmd_seq_applied=p.cmd_seq_applied, flags=p.flags, epoch=p.epoch,
                values=tuple(p.values[:p.len]))


def command_sample(step_index: int, seq: int, t_send_ns: int, deflections_rad) -> CommandSample:
    """An iceoryx2 command payload (section 3.1)."""
    if len(deflections_rad) > MAX_SURFACES:
        raise ValueError(f"at most {MAX_SURFACES} deflections")
    c = CommandSample(version=VERSION, kind=KIND_COMMAND, step_index=step_index, seq=seq, t_send_ns=t_send_ns,
                      len=len(deflections_rad))
    for i, d in enumerate(deflections_rad):
        c.deflections_rad[i] = d
    return c


def check_info(info: dict):
    """RuntimeError unless the plant speaks this protocol version."""
    if info["protocol_version"] != VERSION:
        raise RuntimeError(f"plant speaks protocol v{info['protocol_version']}, this client v{VERSION}")


def run_pitch_hold(plant, args, transport: str) -> dict:
    """Lockstep pitch-attitude hold with pitch-rate damping on the elevator-like surfaces:

        delta = trim + k_theta * (theta - theta_ref) + k_q * q      (clipped to the surface limits)

    After `set_initial_condition(theta = theta0)` + `reset` it waits for the first state of the
    new epoch (the reset's own), then runs `args.steps` steps (command for step k -> state k + 1)
    and returns the summary of tools/python/README.md.
    """
    info = plant.info()
    check_info(info)
    outputs = [o["name"] for o in info["outputs"]]
    surfaces = info["surfaces"]
    i_theta, i_q = outputs.index("theta"), outputs.index("q")
    pitch = [i for i, s in enumerate(surfaces) if s["name"].startswith(("ruddervator", "elevator"))]
    if not pitch:
        raise RuntimeError(f"no elevator-like surface among {[s['name'] for s in surfaces]}")

    s = plant.latest_state()
    if args.theta0 != 0.0:
        for req in ({"op": "set_initial_condition", "values": [["theta", args.theta0]]}, {"op": "reset"}):
            r = plant.control(req)
            if not r["ok"]:
                raise RuntimeError(f"{req['op']} refused: {r['reason']}")
        old = (s["boot_id"], s["epoch"])
        while (s["boot_id"], s["epoch"]) == old:  # states of the old epoch may still be in flight
            s = plant.next_state(args.timeout)
    if not s["flags"] & FLAG_LOCKSTEP:
        raise RuntimeError("the plant is not in lockstep mode")

    seq = s["cmd_seq_applied"] + 1  # continue after whoever commanded the plant before
    theta_first, thetas, qs = s["values"][i_theta], [], []
    sent, start_step = 0, s["step_index"]
    # The plant's trim commands (Info.flight: the surfaces' and, for an engine, the trim
    # throttle); 0 for a plant that does not state them.
    flight = info.get("flight") or {}
    trim = list(flight.get("trim_deflections_rad") or [0.0] * len(surfaces))
    if len(trim) != len(surfaces):
        raise RuntimeError(f"Info.flight has {len(trim)} trim deflections for {len(surfaces)} surfaces")
    for _ in range(args.steps):
        th, q = s["values"][i_theta], s["values"][i_q]
        u = list(trim)
        for i in pitch:
            d = trim[i] + args.k_theta * (th - args.theta_ref) + args.k_q * q
            u[i] = min(max(d, surfaces[i]["min_rad"]), surfaces[i]["max_rad"])
        k = s["step_index"]
        plant.send(k, seq, u)
        sent += 1
        seq += 1
        while True:  # the state of step k + 1 (re-published states of step k are skipped)
            n = plant.next_state(args.timeout)
            if n["boot_id"] != s["boot_id"]:
                raise RuntimeError("the plant restarted")
            if n["epoch"] != s["epoch"]:
                raise RuntimeError("the plant was reset by someone else")
            if n["seq"] <= s["seq"]:
                continue  # an old state delivered late
            if n["step_index"] == k + 1:
                s = n
                break
            if n["step_index"] > k + 1:
                raise RuntimeError(f"expected step {k + 1}, got {n['step_index']}")
        thetas.append(s["values"][i_theta])
        qs.append(s["values"][i_q])

    status = plant.status()
    tail = thetas[-max(1, len(thetas) // 10):]
    return dict(
        transport=transport, plant_id=info["plant_id"], model_hash=info["model_hash"], steps=len(thetas),
        commands_sent=sent, first_step=start_step, last_step=s["step_index"], epoch=s["epoch"],
        sim_time_s=s["sim_time_ns"] * 1e-9, cmd_seq_applied=s["cmd_seq_applied"],
        theta_initial=theta_first, theta_final=thetas[-1] if thetas else theta_first,
        theta_max_abs=max((abs(t) for t in thetas), default=abs(theta_first)),
        theta_tail_max_abs=max((abs(t - args.theta_ref) for t in tail), default=0.0),
        q_final=qs[-1] if qs else 0.0, q_max_abs=max((abs(x) for x in qs), default=0.0),
        counters=status["counters"],
    )


def add_law_arguments(ap):
    """The command-line options of `run_pitch_hold`."""
    ap.add_argument("--plant-id", default="plant0")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--theta0", type=float, default=0.05, help="initial pitch attitude (rad) set via reset")
    ap.add_argument("--theta-ref", type=float, default=0.0)
    ap.add_argument("--k-theta", type=float, default=1.0, help="rad of deflection per rad of theta error")
    ap.add_argument("--k-q", type=float, default=0.3, help="rad of deflection per rad/s of pitch rate")
    ap.add_argument("--timeout", type=float, default=10.0)
