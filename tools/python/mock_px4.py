#!/usr/bin/env python3
"""Mock PX4 for aeroplant's `aeroplant px4` bridge (PX4 `simulator_mavlink` interface).

Behaves on the wire like PX4 SITL in lockstep: it connects as the TCP client to the bridge
(the simulator is the server), sends a HEARTBEAT and one COMMAND_LONG
MAV_CMD_SET_MESSAGE_INTERVAL (HIL_STATE_QUATERNION every 5000 us), then answers every
HIL_SENSOR with exactly one HIL_ACTUATOR_CONTROLS (time_usec of that sensor, flags = 1
lockstep, mode = armed | HIL) and a HEARTBEAT about once per simulated second. It flies a small
attitude hold (roll to 0, pitch to the attitude at the first sample) and an airspeed hold on
the throttle (to the airspeed at the first sample, plus --v-ref-offset) with its own control
allocation to the male-uav surfaces and engine, in the channel order of
config/sitl/male-uav.px4-params:

    ch0 left aileron, ch1 right aileron, ch2 left ruddervator, ch3 right ruddervator (servos,
    -1..1, +1 = trailing edge up: PX4's convention for horizontal and mixed surfaces),
    ch4 motor 1 (0..1).

It checks the bridge's wire behaviour (time_usec = (k + 1) * step, fields_updated, HIL_GPS and
HIL_STATE_QUATERNION time stamps) and prints ONE JSON line on stdout at the end.

Exit codes: 0 ran to --duration-s (or to --exit-after-s, as asked) and every wire check passed;
1 ran to the end but a wire check failed ("ok": false in the summary); 2 did not get to the end
(no connection, connection closed, or no HIL_SENSOR for --io-timeout-s of wall-clock time).

Attitude: the ground truth (HIL_STATE_QUATERNION) that arrived before a HIL_SENSOR in the
stream, i.e. the previous step's, which keeps the run deterministic whatever the TCP
segmentation; before any ground truth: roll and pitch levelled from the first accelerometer
sample (steady flight), then the gyro integrated through the Euler kinematics.

Usage (the bridge listening on 4560):

    tools/python/.venv/bin/python tools/python/mock_px4.py --port 4560 --duration-s 10 --log px4.csv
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

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

G = 9.80665
STEP_US = 4000
GPS_EVERY = 25
FIELDS_ALL = 0x1FFF

# PX4 channel order (PWM_MAIN_FUNC1..5 in config/sitl/male-uav.px4-params).
CH_AIL_L, CH_AIL_R, CH_RV_L, CH_RV_R, CH_MOTOR = 0, 1, 2, 3, 4
# Full-scale deflection of a servo channel, rad: the |gain_rad| of config/sitl/male-uav-px4.toml
# and config/sitl/male-uav-ardupilot.toml (the plant's actuator limit, 20 deg).
FULL_SCALE_RAD = 0.349


class AttitudeHold:
    """PD attitude hold in surface radians, in the autopilot's sign conventions.

    Commands (rad of surface deflection): roll R > 0 rolls right, pitch P > 0 pitches nose up,
    yaw Y > 0 yaws nose right. The male-uav derivatives (trailing edge down positive) give the
    surface deflections that produce them:

        aileron_L = +R, aileron_R = -R                (Cl_delta = +0.159 / -0.159)
        ruddervator_L = -P + Y, ruddervator_R = -P - Y (Cm_delta = -0.948 each; Cn_delta = +0.031 / -0.031)

    Gains (rad of surface per rad, per rad/s), from q = 1531 Pa, S = 11.58 m2, b = 14.84 m,
    c = 0.791 m, Ixx = 1916, Iyy = 3422, Izz = 5178 kg m2:
      roll:  L_dA/Ixx = qSb (2 x 0.159)/Ixx = 43.8 s^-2 per rad, L_p/Ixx = qSb Cl_p b/(2V)/Ixx = -15.4 s^-1;
             k_phi = 0.5 gives poles at -1.6 and -13.8 s^-1 (a 0.6 s roll time constant, well inside
             the 20 rad/s actuators), k_p = 0.05 a little extra rate damping.
      pitch: M_dE/Iyy = qSc (2 x 0.948)/Iyy = 7.8 s^-2 per rad, short period 2.8 rad/s, zeta 0.5;
             k_theta = 1.0 raises it to about 3.8 rad/s, k_q = 0.3 adds 2.3 s^-1 of damping
             (zeta about 0.7), the gains of the repo's lockstep controllers.
      yaw:   N_dR/Izz = qSb (2 x 0.031)/Izz = 3.1 s^-2 per rad, dutch roll about 1.8 rad/s;
             k_r = 0.5 (a yaw damper) adds 1.6 s^-1 of damping.
    Orders of magnitude, to be tuned in closed loop with the real plant.
    """

    def __init__(self, k_phi=0.5, k_p=0.05, k_theta=1.0, k_q=0.3, k_r=0.5, limit_rad=FULL_SCALE_RAD):
        self.k_phi, self.k_p, self.k_theta, self.k_q, self.k_r = k_phi, k_p, k_theta, k_q, k_r
        self.limit = limit_rad

    def commands(self, roll, pitch, pitch_ref, p, q, r):
        """(R, P, Y) in rad of surface, each clipped to the full-scale deflection."""
        clip = lambda x: max(-self.limit, min(self.limit, x))  # noqa: E731
        R = clip(self.k_phi * (0.0 - roll) - self.k_p * p)
        P = clip(self.k_theta * (pitch_ref - pitch) - self.k_q * q)
        Y = clip(-self.k_r * r)
        return R, P, Y


class SpeedHold:
    """PI airspeed hold on the throttle (absolute, 0..1), as both autopilots fly speed:

        throttle = trim + k_v (V_ref - V) + k_i * integral(V_ref - V) dt, clipped to 0..1,

    the integral frozen while the throttle is clipped. trim is the airframe's trim throttle
    (PX4 FW_THR_TRIM, ArduPlane TRIM_THROTTLE: 0.48 for male-uav at 50 m/s, the case's [thrust]).
    Gains from the male-uav case: 1200 N at full throttle on 1000 kg, the drag slope
    dD/dV = 2 D0/V0 = 23 N per m/s at 50 m/s: k_v = 0.1 (120 N per m/s) gives a speed time
    constant of about 1000/(120 + 23) = 7 s with the pitch attitude held, slow beside the
    engine's 0.5 s lag; k_i = 0.01 per m takes out the steady error in a few tens of seconds.
    """

    def __init__(self, trim=0.48, k_v=0.1, k_i=0.01):
        self.trim, self.k_v, self.k_i = trim, k_v, k_i
        self.integral = 0.0

    def throttle(self, v_ref, v, dt):
        e = v_ref - v
        u = self.trim + self.k_v * e + self.k_i * (self.integral + e * dt)
        if 0.0 <= u <= 1.0:
            self.integral += e * dt
        return max(0.0, min(1.0, u))


class SpeedStats:
    """Airspeed error statistics for the summary: the largest |V - V_ref| and the mean error
    over the last `tail_s` seconds of the run."""

    def __init__(self, duration_s, tail_s=10.0):
        self.tail_from = duration_s - tail_s
        self.max_abs = 0.0
        self.tail_sum, self.tail_n = 0.0, 0

    def add(self, t_s, v_ref, v):
        e = v - v_ref
        self.max_abs = max(self.max_abs, abs(e))
        if t_s >= self.tail_from:
            self.tail_sum += e
            self.tail_n += 1

    def into(self, s):
        s["max_abs_speed_err"] = self.max_abs
        s["mean_speed_err_tail"] = self.tail_sum / self.tail_n if self.tail_n else None


def px4_allocation(R, P, Y):
    """PX4-style servo outputs (-1..1, +1 = trailing edge up) of ch0..ch3 for (R, P, Y) rad.

    Surface deflection (trailing edge down) = -FULL_SCALE_RAD * u, so u = -delta / FULL_SCALE_RAD:
      ch0 = -R/fs (CA_SV_CS0_TRQ_R < 0), ch1 = +R/fs (CS1_TRQ_R > 0),
      ch2 = (P - Y)/fs (CS2_TRQ_P > 0, CS2_TRQ_Y < 0), ch3 = (P + Y)/fs (CS3_TRQ_P > 0, CS3_TRQ_Y > 0).
    The yaw signs are those of an inverted V: the opposite of PX4's upright V-tail defaults.
    """
    fs = FULL_SCALE_RAD
    u = [-R / fs, R / fs, (P - Y) / fs, (P + Y) / fs]
    return [max(-1.0, min(1.0, x)) for x in u]


def bad_frames(mav, time_usec, step_us=STEP_US):
    """One of each kind of bad input the bridge must drop and count, sent before an answer:
    garbage bytes, a HIL_ACTUATOR_CONTROLS with a corrupted checksum, a message id the bridge
    does not know (SYSTEM_TIME), a MAVLink 1 HEARTBEAT, and a HIL_ACTUATOR_CONTROLS for an older
    time (a duplicate). The answer itself then carries a NaN control (see --bad-frames)."""
    garbage = b"\x00\x11 not a MAVLink frame \x22"
    good = bytearray(mav.hil_actuator_controls_encode(time_usec, [0.0] * 16, 0, 1).pack(mav))
    good[-1] ^= 0xFF
    unknown = mav.system_time_encode(0, 0).pack(mav)
    payload = struct.pack("<IBBBBB", 0, mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 3)
    hdr = struct.pack("<BBBBB", len(payload), 0, 255, 0, 0)
    crc = mavlink2.x25crc(hdr + payload)
    crc.accumulate(bytes([50]))  # HEARTBEAT's CRC_EXTRA
    v1 = b"\xfe" + hdr + payload + struct.pack("<H", crc.crc)
    dup = mav.hil_actuator_controls_encode(time_usec - step_us, [0.0] * 16, 0, 1).pack(mav)
    return garbage + bytes(good) + unknown + v1 + dup


def quat_to_euler(w, x, y, z):
    """Roll, pitch, yaw (rad, ZYX) of the body FRD -> NED quaternion [w, x, y, z]."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    pitch = math.asin(s)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


class GyroAttitude:
    """Fallback attitude: levelled from the specific force, then the gyro integrated."""

    def __init__(self, start=None):
        """`start`: (roll, pitch) known at the first sample (else levelled from the specific
        force, which turbulence biases)."""
        self.roll, self.pitch = start if start is not None else (None, None)
        self.last_t = None

    def update(self, t_usec, acc, gyro):
        if self.last_t is None and self.roll is not None:
            pass
        elif self.roll is None:
            ax, ay, az = acc
            self.roll = math.atan2(-ay, -az)
            self.pitch = math.atan2(ax, math.hypot(ay, az))
        else:
            dt = (t_usec - self.last_t) * 1e-6
            p, q, r = gyro
            phi, th = self.roll, self.pitch
            self.roll += dt * (p + (q * math.sin(phi) + r * math.cos(phi)) * math.tan(th))
            self.pitch += dt * (q * math.cos(phi) - r * math.sin(phi))
        self.last_t = t_usec
        return self.roll, self.pitch


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=4560)
    ap.add_argument("--duration-s", type=float, default=10.0, help="simulated seconds, by HIL_SENSOR time_usec")
    ap.add_argument("--log", help="CSV file, one row per HIL_SENSOR")
    ap.add_argument("--connect-timeout-s", type=float, default=10.0, help="keep retrying the connection this long")
    ap.add_argument("--io-timeout-s", type=float, default=10.0, help="wall-clock wait for the next HIL_SENSOR")
    ap.add_argument("--exit-after-s", type=float, help="stop answering at this sim time and exit abruptly")
    ap.add_argument("--step-us", type=int, default=STEP_US, help="the time_usec step the bridge must use")
    ap.add_argument("--theta-ref", type=float, help="pitch reference, rad (default: the pitch at the first sample)")
    ap.add_argument("--theta-ref-offset", type=float, default=0.0, help="added to the pitch reference, rad (a step command)")
    ap.add_argument("--throttle-trim", type=float, default=0.48, help="trim throttle 0..1 (FW_THR_TRIM)")
    ap.add_argument("--v-ref", type=float, help="airspeed reference, m/s (default: the airspeed at the first sample)")
    ap.add_argument("--v-ref-offset", type=float, default=0.0, help="added to the airspeed reference, m/s (a step command)")
    ap.add_argument("--k-v", type=float, default=0.1, help="throttle per m/s of airspeed error")
    ap.add_argument("--k-vi", type=float, default=0.01, help="throttle per m of integrated airspeed error")
    ap.add_argument("--bad-frames", type=int, default=0,
                    help="before each of the first N answers, one of each bad frame (see bad_frames), and a NaN control in the answer")
    ap.add_argument("--k-phi", type=float, default=0.5)
    ap.add_argument("--k-p", type=float, default=0.05)
    ap.add_argument("--k-theta", type=float, default=1.0)
    ap.add_argument("--k-q", type=float, default=0.3)
    ap.add_argument("--k-r", type=float, default=0.5)
    return ap.parse_args(argv)


def connect(host, port, timeout_s):
    """PX4's behaviour: retry the connection until the simulator accepts."""
    deadline = time.monotonic() + timeout_s
    while True:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        try:
            s.connect((host, port))
            return s
        except OSError:
            s.close()
            if time.monotonic() >= deadline:
                return None
            time.sleep(0.05)


def main(argv=None):
    a = parse_args(argv)
    law = AttitudeHold(a.k_phi, a.k_p, a.k_theta, a.k_q, a.k_r)
    speed = SpeedHold(a.throttle_trim, a.k_v, a.k_vi)
    speed_stats = SpeedStats(a.duration_s)
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.robust_parsing = True

    s = {
        "mock": "px4",
        "hil_sensor": 0,
        "time_usec_first": None,
        "time_usec_last": None,
        "time_usec_diffs": set(),
        "time_repeated": False,
        "time_went_back": False,
        "fields_updated_seen": set(),
        "hil_gps": 0,
        "hil_gps_intervals_us": set(),
        "hil_gps_time_mismatch": 0,
        "hil_state_quaternion": 0,
        "hil_state_quaternion_time_mismatch": 0,
        "actuator_controls_sent": 0,
        "bad_frames_sent": 0,
        "heartbeats_sent": 0,
        "other_messages": {},
        "decode_errors": 0,
        "decode_error_samples": [],
        "max_abs_roll": 0.0,
        "max_abs_pitch_err": 0.0,
        "pitch_ref": None,
        "v_ref": None,
        "airspeed_last": None,
        "throttle_last": None,
        "attitude_source_first": None,
        "stopped": None,
    }

    def send(msg):
        buf = msg.pack(mav)
        mav.seq = (mav.seq + 1) % 256
        sock.sendall(buf)

    def heartbeat():
        send(mav.heartbeat_encode(
            mavlink2.MAV_TYPE_FIXED_WING, mavlink2.MAV_AUTOPILOT_PX4,
            mavlink2.MAV_MODE_FLAG_SAFETY_ARMED | mavlink2.MAV_MODE_FLAG_HIL_ENABLED | mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            0, mavlink2.MAV_STATE_ACTIVE, 3))
        s["heartbeats_sent"] += 1

    sock = connect(a.host, a.port, a.connect_timeout_s)
    if sock is None:
        s["stopped"] = "connect_timeout"
        return finish(s, 2)

    log_f = open(a.log, "w", newline="") if a.log else None
    log_w = None
    if log_f:
        log_w = csv.writer(log_f)
        log_w.writerow(["time_usec", "xgyro", "ygyro", "zgyro", "xacc", "yacc", "zacc", "abs_pressure",
                        "roll", "pitch", "att_source", "airspeed", "c0_ail_l", "c1_ail_r", "c2_rv_l", "c3_rv_r",
                        "c4_motor"])

    duration_us = round(a.duration_s * 1e6)
    exit_us = round(a.exit_after_s * 1e6) if a.exit_after_s is not None else None
    truth = None  # (roll, pitch, yaw, p, q, r, time_usec) of the last HIL_STATE_QUATERNION
    # With a pitch reference given, the start attitude is taken as known (wings level at the
    # reference), as after an estimator's alignment.
    gyro_att = GyroAttitude(None if a.theta_ref is None else (0.0, a.theta_ref))
    last_gps_t = None
    next_hb_us = 1_000_000
    code = 2
    sock.settimeout(a.io_timeout_s)
    try:
        heartbeat()
        send(mav.command_long_encode(0, 0, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                     float(mavlink2.MAVLINK_MSG_ID_HIL_STATE_QUATERNION), 5000.0, 0, 0, 0, 0, 0))
        done = False
        while not done:
            try:
                data = sock.recv(65536)
            except socket.timeout:
                s["stopped"] = "io_timeout"
                break
            except OSError as e:
                s["stopped"] = f"socket_error: {e}"
                break
            if not data:
                s["stopped"] = "closed_by_bridge"
                break
            msgs = mav.parse_buffer(data) or []
            for m in msgs:
                t = m.get_type()
                if t == "BAD_DATA":
                    s["decode_errors"] += 1
                    if len(s["decode_error_samples"]) < 5:
                        s["decode_error_samples"].append(str(getattr(m, "reason", "bad data")))
                    continue
                if t == "HIL_STATE_QUATERNION":
                    s["hil_state_quaternion"] += 1
                    if m.time_usec != s["time_usec_last"]:
                        s["hil_state_quaternion_time_mismatch"] += 1
                    q = m.attitude_quaternion
                    r_, p_, y_ = quat_to_euler(q[0], q[1], q[2], q[3])
                    truth = (r_, p_, y_, m.rollspeed, m.pitchspeed, m.yawspeed, m.time_usec, m.true_airspeed * 0.01)
                    continue
                if t == "HIL_GPS":
                    s["hil_gps"] += 1
                    if m.time_usec != s["time_usec_last"]:
                        s["hil_gps_time_mismatch"] += 1
                    if last_gps_t is not None:
                        s["hil_gps_intervals_us"].add(m.time_usec - last_gps_t)
                    last_gps_t = m.time_usec
                    continue
                if t != "HIL_SENSOR":
                    s["other_messages"][t] = s["other_messages"].get(t, 0) + 1
                    continue
                # --- one HIL_SENSOR: check, decide, answer ---
                tu = m.time_usec
                s["hil_sensor"] += 1
                s["fields_updated_seen"].add(m.fields_updated)
                if s["time_usec_first"] is None:
                    s["time_usec_first"] = tu
                else:
                    d = tu - s["time_usec_last"]
                    s["time_usec_diffs"].add(d)
                    if d == 0:
                        s["time_repeated"] = True
                    elif d < 0:
                        s["time_went_back"] = True
                s["time_usec_last"] = tu
                if exit_us is not None and tu >= exit_us:
                    s["stopped"] = "exit_after"
                    code = 0
                    done = True
                    break
                gyro = (m.xgyro, m.ygyro, m.zgyro)
                acc = (m.xacc, m.yacc, m.zacc)
                g_roll, g_pitch = gyro_att.update(tu, acc, gyro)
                # Airspeed: the ground truth's, else from the differential pressure (hPa, ISA sea level).
                v_air = math.sqrt(max(0.0, 2.0 * m.diff_pressure * 100.0 / 1.225))
                if truth is not None:
                    roll, pitch, p, q, r, src = truth[0], truth[1], truth[3], truth[4], truth[5], "truth"
                    v_air = truth[7]
                else:
                    roll, pitch, (p, q, r), src = g_roll, g_pitch, gyro, "gyro"
                if s["pitch_ref"] is None:
                    s["pitch_ref"] = (a.theta_ref if a.theta_ref is not None else pitch) + a.theta_ref_offset
                    s["attitude_source_first"] = src
                if s["v_ref"] is None:
                    s["v_ref"] = (a.v_ref if a.v_ref is not None else v_air) + a.v_ref_offset
                speed_stats.add(tu * 1e-6, s["v_ref"], v_air)
                s["max_abs_roll"] = max(s["max_abs_roll"], abs(roll))
                s["max_abs_pitch_err"] = max(s["max_abs_pitch_err"], abs(pitch - s["pitch_ref"]))
                R, P, Y = law.commands(roll, pitch, s["pitch_ref"], p, q, r)
                u = px4_allocation(R, P, Y)
                controls = [0.0] * 16
                controls[CH_AIL_L:CH_RV_R + 1] = u
                controls[CH_MOTOR] = speed.throttle(s["v_ref"], v_air, a.step_us * 1e-6)
                s["airspeed_last"], s["throttle_last"] = v_air, controls[CH_MOTOR]
                if s["hil_sensor"] <= a.bad_frames:
                    sock.sendall(bad_frames(mav, tu, a.step_us))
                    s["bad_frames_sent"] += 1
                    controls[CH_AIL_L] = float("nan")
                send(mav.hil_actuator_controls_encode(
                    tu, controls,
                    mavlink2.MAV_MODE_FLAG_SAFETY_ARMED | mavlink2.MAV_MODE_FLAG_HIL_ENABLED, 1))
                s["actuator_controls_sent"] += 1
                if log_w:
                    log_w.writerow([tu, *gyro, *acc, m.abs_pressure, roll, pitch, src, v_air, *controls[:5]])
                if tu >= next_hb_us:
                    heartbeat()
                    next_hb_us += 1_000_000
                if tu >= duration_us:
                    s["stopped"] = "duration"
                    code = 0
                    done = True
                    break
    finally:
        if log_f:
            log_f.close()
        if s["stopped"] == "exit_after":
            # abrupt: reset the connection instead of a clean shutdown
            try:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            except OSError:
                pass
        elif s["stopped"] == "duration":
            # clean end: FIN after the last answer, then drain what the bridge still sends (closing
            # with unread data would reset the connection and could drop our last frames there)
            try:
                sock.shutdown(socket.SHUT_WR)
                sock.settimeout(1.0)
                while sock.recv(65536):
                    pass
            except OSError:
                pass
        sock.close()

    speed_stats.into(s)
    if code == 0 and not checks_ok(s, a.step_us):
        code = 1
    return finish(s, code, a.step_us)


def checks_ok(s, step_us=STEP_US):
    return (s["hil_sensor"] > 0
            and s["time_usec_first"] == step_us
            and s["time_usec_diffs"] <= {step_us}
            and not s["time_repeated"] and not s["time_went_back"]
            and s["fields_updated_seen"] == {FIELDS_ALL}
            and s["decode_errors"] == 0
            and s["hil_gps"] > 0
            and s["hil_gps_intervals_us"] <= {GPS_EVERY * step_us}
            and s["hil_gps_time_mismatch"] == 0
            and s["hil_state_quaternion_time_mismatch"] == 0)


def finish(s, code, step_us=STEP_US):
    out = dict(s)
    for k in ("time_usec_diffs", "fields_updated_seen", "hil_gps_intervals_us"):
        out[k] = sorted(out[k])
    out["ok"] = code == 0
    out["exit_code"] = code
    print(json.dumps(out, sort_keys=True), flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
