#!/usr/bin/env python3
"""Mock ArduPilot SITL (`--model JSON`) for aeroplant's `aeroplant ardupilot` bridge.

Behaves on the wire like ArduPlane SITL with the JSON physics backend in lockstep: from its own
UDP socket it sends the binary servo packet (little-endian uint16 magic 18458, uint16
frame_rate, uint32 frame_count, uint16 pwm[16]) to the bridge, waits for the one JSON reply
("\\n{...}\\n"), re-sends the same frame_count when no reply came within --resend-s (ArduPilot
does that after a timeout so that a restarted backend can pick up), and only then sends the
next frame. It flies the same attitude hold as mock_px4.py (roll to 0, pitch to the attitude at
the first reply) with ArduPlane's output functions of config/sitl/male-uav.ardupilot.parm:

    SERVO1 (pwm[0]) aileron (4)          left aileron
    SERVO2 (pwm[1]) aileron (4)          right aileron
    SERVO3 (pwm[2]) VTailRight (80)      left ruddervator  (inverted V: see the parm file)
    SERVO4 (pwm[3]) VTailLeft (79)       right ruddervator
    SERVO5 (pwm[4]) throttle (70)
    other channels 0 (not configured)

with ArduPlane's scaled outputs (aileron > 0 roll right, elevator > 0 nose up, rudder > 0 nose
right), its V-tail mixer (VTailRight = (elevator - rudder) * MIXING_GAIN, VTailLeft =
(elevator + rudder) * MIXING_GAIN) and PWM = trim + (max - trim) * u above trim, trim +
(trim - min) * u below (SERVOn_REVERSED = 0, 1000/1500/2000 us).

Checks: the reply to the k-th new frame has timestamp k / frame_rate (within 1e-9 s; the first,
frame_count 0, is the initial state at 0), the framing, the mandatory fields; --duplicate-every N
re-sends every N-th frame once on purpose and checks that the reply repeats byte for byte (no
step); --bad-packets N sends N malformed packets (wrong magic, wrong size, alternately), one
before each of the first N frames: the bridge must drop them without a reply.

Exit codes: 0 ran to --duration-s (or to --exit-after-s) and every check passed; 1 ran to the end
but a check failed; 2 did not get to the end (no reply within --io-timeout-s of wall-clock time).
Prints ONE JSON line on stdout.

Usage (the bridge bound to 9002):

    tools/python/.venv/bin/python tools/python/mock_ardupilot.py --port 9002 --duration-s 10 --bad-packets 4
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import socket
import struct
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mock_px4 import FULL_SCALE_RAD, AttitudeHold, SpeedHold, SpeedStats, quat_to_euler  # noqa: E402

MAGIC_16 = 18458
N_PWM = 16
TS_TOL = 1e-9
MIXING_GAIN = 0.5  # ArduPlane's default, kept in config/sitl/male-uav.ardupilot.parm
SERVO_MIN, SERVO_TRIM, SERVO_MAX = 1000, 1500, 2000
CH_AIL_L, CH_AIL_R, CH_RV_L, CH_RV_R, CH_THR = 0, 1, 2, 3, 4


def servo_packet(frame_rate, frame_count, pwm, magic=MAGIC_16):
    return struct.pack("<HHI16H", magic, frame_rate, frame_count & 0xFFFFFFFF, *pwm)


def bad_packet(i, frame_rate, frame_count):
    """The i-th malformed packet: wrong magic (right size) or right magic with a wrong size."""
    good = servo_packet(frame_rate, frame_count, [SERVO_TRIM] * N_PWM)
    if i % 2 == 0:
        return struct.pack("<H", 12345) + good[2:]
    return good[:30]


def pwm_of(u):
    """ArduPilot's SRV_Channel scaling of u in -1..1 (not reversed)."""
    u = max(-1.0, min(1.0, u))
    if u >= 0:
        return int(round(SERVO_TRIM + (SERVO_MAX - SERVO_TRIM) * u))
    return int(round(SERVO_TRIM + (SERVO_TRIM - SERVO_MIN) * u))


def ardupilot_outputs(R, P, Y, throttle, mixing_gain=MIXING_GAIN):
    """pwm[16] for the surface commands (R, P, Y) rad (see AttitudeHold for the signs).

    Mapping (config/sitl/male-uav-ardupilot.toml): aileron_L = +fs u0, aileron_R = -fs u1,
    ruddervator_L = -fs u2, ruddervator_R = -fs u3 (fs = FULL_SCALE_RAD). So
      aileron (roll right > 0): A = R / fs on both aileron servos;
      elevator E = P / (fs MIXING_GAIN), rudder Rd = Y / (fs MIXING_GAIN):
      u2 = VTailRight = (E - Rd) MIXING_GAIN -> ruddervator_L = -P + Y,
      u3 = VTailLeft  = (E + Rd) MIXING_GAIN -> ruddervator_R = -P - Y.
    """
    clip = lambda x: max(-1.0, min(1.0, x))  # noqa: E731
    fs = FULL_SCALE_RAD
    A = clip(R / fs)
    E = clip(P / (fs * mixing_gain))
    Rd = clip(Y / (fs * mixing_gain))
    pwm = [0] * N_PWM
    pwm[CH_AIL_L] = pwm_of(A)
    pwm[CH_AIL_R] = pwm_of(A)
    pwm[CH_RV_L] = pwm_of(clip((E - Rd) * mixing_gain))
    pwm[CH_RV_R] = pwm_of(clip((E + Rd) * mixing_gain))
    pwm[CH_THR] = int(round(SERVO_MIN + (SERVO_MAX - SERVO_MIN) * max(0.0, min(1.0, throttle))))
    return pwm


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=9002)
    ap.add_argument("--bind-port", type=int, default=0, help="local UDP port (0: any)")
    ap.add_argument("--duration-s", type=float, default=10.0, help="simulated seconds, by frame")
    ap.add_argument("--log", help="CSV file, one row per accepted reply")
    ap.add_argument("--frame-rate", type=int, default=250)
    ap.add_argument("--exit-after-s", type=float, help="send no frame at or after this sim time and exit")
    ap.add_argument("--bad-packets", type=int, default=0, help="malformed packets to interleave at the start")
    ap.add_argument("--duplicate-every", type=int, default=0, help="re-send every N-th frame once (0: never)")
    ap.add_argument("--resend-s", type=float, default=0.5, help="wall-clock wait before re-sending a frame")
    ap.add_argument("--io-timeout-s", type=float, default=10.0, help="give up on a frame after this long")
    ap.add_argument("--theta-ref", type=float, help="pitch reference, rad (default: the pitch of the first reply)")
    ap.add_argument("--theta-ref-offset", type=float, default=0.0)
    ap.add_argument("--throttle-trim", type=float, default=0.48, help="trim throttle 0..1 (TRIM_THROTTLE / 100)")
    ap.add_argument("--v-ref", type=float, help="airspeed reference, m/s (default: the airspeed of the first reply)")
    ap.add_argument("--v-ref-offset", type=float, default=0.0, help="added to the airspeed reference, m/s")
    ap.add_argument("--k-v", type=float, default=0.1, help="throttle per m/s of airspeed error")
    ap.add_argument("--k-vi", type=float, default=0.01, help="throttle per m of integrated airspeed error")
    ap.add_argument("--mixing-gain", type=float, default=MIXING_GAIN)
    ap.add_argument("--k-phi", type=float, default=0.5)
    ap.add_argument("--k-p", type=float, default=0.05)
    ap.add_argument("--k-theta", type=float, default=1.0)
    ap.add_argument("--k-q", type=float, default=0.3)
    ap.add_argument("--k-r", type=float, default=0.5)
    return ap.parse_args(argv)


def decode_reply(data):
    """The JSON object of one reply, or raise ValueError naming the problem."""
    if not (data.startswith(b"\n") and data.endswith(b"\n")):
        raise ValueError("reply not framed as \\n{...}\\n")
    obj = json.loads(data.decode("ascii"))
    if not isinstance(obj, dict):
        raise ValueError("reply is not a JSON object")
    return obj


MANDATORY = ("timestamp", "imu", "position", "velocity")


def main(argv=None):
    a = parse_args(argv)
    law = AttitudeHold(a.k_phi, a.k_p, a.k_theta, a.k_q, a.k_r)
    rate = a.frame_rate
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", a.bind_port))
    dest = (a.host, a.port)

    s = {
        "mock": "ardupilot",
        "frame_rate": rate,
        "frames_sent": 0,
        "packets_sent": 0,
        "replies": 0,
        "timestamp_first": None,
        "timestamp_last": None,
        "timestamp_diffs": set(),
        "timestamp_errors": 0,
        "time_repeated": False,
        "time_went_back": False,
        "resends": 0,
        "stale_replies": 0,
        "duplicates_sent": 0,
        "duplicate_mismatch": 0,
        "bad_packets_sent": 0,
        "decode_errors": 0,
        "decode_error_samples": [],
        "missing_fields": 0,
        "max_abs_roll": 0.0,
        "max_abs_pitch_err": 0.0,
        "pitch_ref": None,
        "accel_body_first": None,
        "airspeed_first": None,
        "v_ref": None,
        "airspeed_last": None,
        "throttle_last": None,
        "stopped": None,
    }

    log_f = open(a.log, "w", newline="") if a.log else None
    log_w = csv.writer(log_f) if log_f else None
    if log_w:
        log_w.writerow(["frame_count", "timestamp", "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z",
                        "roll", "pitch", "airspeed", "pwm0_ail_l", "pwm1_ail_r", "pwm2_rv_l", "pwm3_rv_r", "pwm4_thr"])

    n_frames = round(a.duration_s * rate)  # frames 0..n_frames: the last one's state is at duration_s
    speed = SpeedHold(a.throttle_trim, a.k_v, a.k_vi)
    speed_stats = SpeedStats(a.duration_s)
    pwm = ardupilot_outputs(0.0, 0.0, 0.0, a.throttle_trim, a.mixing_gain)
    last_raw = None
    bad_left = a.bad_packets
    code = 2

    def send(pkt):
        sock.sendto(pkt, dest)
        s["packets_sent"] += 1

    def await_reply(pkt, allow_stale):
        """The next reply that is not a stale copy of the last one (unless allow_stale)."""
        start = time.monotonic()
        next_resend = start + a.resend_s
        while True:
            now = time.monotonic()
            if now - start >= a.io_timeout_s:
                return None
            sock.settimeout(max(1e-3, min(next_resend, start + a.io_timeout_s) - now))
            try:
                data, _ = sock.recvfrom(65536)
            except socket.timeout:
                if time.monotonic() >= next_resend:
                    send(pkt)
                    s["resends"] += 1
                    next_resend = time.monotonic() + a.resend_s
                continue
            if not allow_stale and last_raw is not None and data == last_raw:
                s["stale_replies"] += 1
                continue
            try:
                obj = decode_reply(data)
            except (ValueError, UnicodeDecodeError) as e:
                s["decode_errors"] += 1
                if len(s["decode_error_samples"]) < 5:
                    s["decode_error_samples"].append(str(e)[:120])
                continue
            return data, obj

    try:
        for k in range(n_frames + 1):
            t_k = k / rate
            if a.exit_after_s is not None and t_k >= a.exit_after_s:
                s["stopped"] = "exit_after"
                code = 0
                break
            if bad_left > 0:
                send(bad_packet(a.bad_packets - bad_left, rate, k))
                s["bad_packets_sent"] += 1
                bad_left -= 1
            pkt = servo_packet(rate, k, pwm)
            send(pkt)
            s["frames_sent"] += 1
            got = await_reply(pkt, allow_stale=False)
            if got is None:
                s["stopped"] = f"io_timeout at frame {k}"
                break
            raw, obj = got
            s["replies"] += 1
            if a.duplicate_every and k > 0 and k % a.duplicate_every == 0:
                send(pkt)
                s["duplicates_sent"] += 1
                last_raw_saved = raw
                dup = await_reply(pkt, allow_stale=True)
                if dup is None:
                    s["stopped"] = f"io_timeout at duplicate of frame {k}"
                    break
                if dup[0] != last_raw_saved:
                    s["duplicate_mismatch"] += 1
            last_raw = raw
            if any(f not in obj for f in MANDATORY) or "quaternion" not in obj and "attitude" not in obj:
                s["missing_fields"] += 1
                continue
            ts = float(obj["timestamp"])
            if s["timestamp_first"] is None:
                s["timestamp_first"] = ts
            else:
                d = ts - s["timestamp_last"]
                s["timestamp_diffs"].add(round(d, 12))
                if d == 0:
                    s["time_repeated"] = True
                elif d < 0:
                    s["time_went_back"] = True
            s["timestamp_last"] = ts
            if abs(ts - t_k) > TS_TOL:
                s["timestamp_errors"] += 1
            imu = obj["imu"]
            gyro = [float(x) for x in imu["gyro"]]
            acc = [float(x) for x in imu["accel_body"]]
            if "quaternion" in obj:
                roll, pitch, _ = quat_to_euler(*[float(x) for x in obj["quaternion"]])
            else:
                roll, pitch = float(obj["attitude"][0]), float(obj["attitude"][1])
            if s["pitch_ref"] is None:
                s["pitch_ref"] = (a.theta_ref if a.theta_ref is not None else pitch) + a.theta_ref_offset
                s["accel_body_first"] = acc
                s["airspeed_first"] = obj.get("airspeed")
            s["max_abs_roll"] = max(s["max_abs_roll"], abs(roll))
            s["max_abs_pitch_err"] = max(s["max_abs_pitch_err"], abs(pitch - s["pitch_ref"]))
            R, P, Y = law.commands(roll, pitch, s["pitch_ref"], *gyro)
            v_air = float(obj["airspeed"]) if "airspeed" in obj else math.sqrt(sum(float(x) ** 2 for x in obj["velocity"]))
            if s["v_ref"] is None:
                s["v_ref"] = (a.v_ref if a.v_ref is not None else v_air) + a.v_ref_offset
            speed_stats.add(t_k, s["v_ref"], v_air)
            throttle = speed.throttle(s["v_ref"], v_air, 1.0 / rate)
            s["airspeed_last"], s["throttle_last"] = v_air, throttle
            pwm = ardupilot_outputs(R, P, Y, throttle, a.mixing_gain)
            if log_w:
                log_w.writerow([k, ts, *gyro, *acc, roll, pitch, obj.get("airspeed", ""), *pwm[:5]])
        else:
            s["stopped"] = "duration"
            code = 0
    finally:
        if log_f:
            log_f.close()
        sock.close()

    speed_stats.into(s)
    ok = (s["replies"] > 0 and s["timestamp_first"] == 0.0 and s["timestamp_errors"] == 0
          and not s["time_repeated"] and not s["time_went_back"] and s["decode_errors"] == 0
          and s["missing_fields"] == 0 and s["duplicate_mismatch"] == 0
          and s["stale_replies"] <= s["resends"]
          and all(abs(d - 1.0 / rate) <= TS_TOL for d in s["timestamp_diffs"]))
    if code == 0 and not ok:
        code = 1
    s["timestamp_diffs"] = sorted(s["timestamp_diffs"])
    s["ok"] = code == 0
    s["exit_code"] = code
    print(json.dumps(s, sort_keys=True), flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
