#!/usr/bin/env python3
"""Self-test of mock_px4.py and mock_ardupilot.py without the Rust bridges.

Runs each mock as a subprocess against a tiny in-process fake bridge that follows the bridge
contract (PX4: TCP server, first HIL_SENSOR on connect, lockstep HIL_ACTUATOR_CONTROLS ->
step -> HIL_SENSOR with time_usec = (k + 1) * 4000, HIL_GPS every 25th step, HIL_STATE_QUATERNION
once asked for; ArduPilot: UDP, servo packet -> step 1/frame_rate -> "\\n{json}\\n", repeats
answered without stepping, malformed packets dropped and counted). The fake's plant is a crude
rigid roll / pitch / yaw-rate model built from the male-uav case's derivatives and inertias,
driven through the mapping tables of config/sitl/, so a wrong sign anywhere in mock
allocation -> table -> derivatives shows up as a diverging attitude. Also checks the tables
and the parameter files against each other and against the case.

    tools/python/.venv/bin/python tools/python/test_mocks.py     # exits non-zero on a failure
"""

from __future__ import annotations

import json
import math
import os
import re
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import tomllib

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
import mock_ardupilot  # noqa: E402
import mock_px4  # noqa: E402

CASE = os.path.join(ROOT, "config", "cases", "male-uav")
SITL = os.path.join(ROOT, "config", "sitl")
SURFACES = ["aileron_L", "aileron_R", "ruddervator_L", "ruddervator_R"]
G = 9.80665


def load_toml(path):
    with open(path, "rb") as f:
        return tomllib.load(f)


class Mapping:
    """The aeroplant-sitl mapping semantics (tools/sitl/src/mapping.rs), in Python."""

    def __init__(self, table):
        self.input = table["input"]
        self.cal = {p["channel"]: (p.get("min_us", 1000), p.get("trim_us", 1500), p.get("max_us", 2000))
                    for p in table.get("pwm", [])}
        self.surfaces = table["surface"]

    def norm(self, ch, v):
        if self.input == "px4":
            return max(-1.0, min(1.0, float(v)))
        if v == 0:
            return 0.0
        lo, tr, hi = self.cal.get(ch, (1000, 1500, 2000))
        u = (v - tr) / (hi - tr) if v >= tr else (v - tr) / (tr - lo)
        return max(-1.0, min(1.0, u))

    def __call__(self, values):
        out = {}
        for s in self.surfaces:
            d = sum(t["gain_rad"] * self.norm(t["channel"], values[t["channel"]]) for t in s["mix"])
            out[s["name"]] = max(s["min_rad"], min(s["max_rad"], d))
        return out


class CrudeAircraft:
    """Rigid roll, pitch and yaw-rate dynamics about trim from the case's derivatives."""

    def __init__(self, phi0=0.1, dtheta0=0.0, q0=0.05, r0=0.05):
        man = load_toml(os.path.join(CASE, "manifest.toml"))
        der = load_toml(os.path.join(CASE, "derivatives.toml"))
        fc, ref, m = man["flight_condition"], man["reference"], man["mass"]
        qd, S, b, c, V = fc["q_inf"], ref["S"], ref["b_span"], ref["c_ref"], fc["V"]
        self.V = V
        self.theta0 = math.radians(fc["theta0_deg"])
        self.Lp = qd * S * b * der["lateral"]["Cl_p"] * b / (2 * V) / m["Ixx"]
        self.Nr = qd * S * b * der["lateral"]["Cn_r"] * b / (2 * V) / m["Izz"]
        self.Ma = qd * S * c * der["longitudinal"]["Cm_alpha"] / m["Iyy"]
        self.Mq = qd * S * c * der["longitudinal"]["Cm_q"] * c / (2 * V) / m["Iyy"]
        self.Ld = {n: qd * S * b * der["control"][n]["Cl_delta"] / m["Ixx"] for n in SURFACES}
        self.Md = {n: qd * S * c * der["control"][n]["Cm_delta"] / m["Iyy"] for n in SURFACES}
        self.Nd = {n: qd * S * b * der["control"][n]["Cn_delta"] / m["Izz"] for n in SURFACES}
        self.init = (phi0, dtheta0, q0, r0)
        self.reset()

    def reset(self):
        phi0, dth0, q0, r0 = self.init
        self.phi, self.theta, self.psi = phi0, self.theta0 + dth0, 0.0
        self.p, self.q, self.r = 0.0, q0, r0
        self.t = 0.0

    def step(self, delta, dt):
        pd = self.Lp * self.p + sum(self.Ld[n] * delta[n] for n in SURFACES)
        qd = self.Ma * (self.theta - self.theta0) + self.Mq * self.q + sum(self.Md[n] * delta[n] for n in SURFACES)
        rd = self.Nr * self.r + sum(self.Nd[n] * delta[n] for n in SURFACES)
        self.p += dt * pd
        self.q += dt * qd
        self.r += dt * rd
        self.phi += dt * self.p
        self.theta += dt * self.q
        self.psi += dt * self.r
        self.t += dt

    def quaternion(self):
        cr, sr = math.cos(self.phi / 2), math.sin(self.phi / 2)
        cp, sp = math.cos(self.theta / 2), math.sin(self.theta / 2)
        cy, sy = math.cos(self.psi / 2), math.sin(self.psi / 2)
        return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]

    def specific_force(self):
        return (G * math.sin(self.theta), -G * math.sin(self.phi) * math.cos(self.theta),
                -G * math.cos(self.phi) * math.cos(self.theta))


# ----------------------------------------------------------------------------- fake PX4 bridge
class FakePx4Bridge(threading.Thread):
    def __init__(self, table, step_us=4000, skip_at=None, corrupt_at=None, gps_every=25):
        super().__init__(daemon=True)
        self.map = Mapping(table)
        self.plant = CrudeAircraft()
        self.step_us, self.skip_at, self.corrupt_at, self.gps_every = step_us, skip_at, corrupt_at, gps_every
        self.srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.srv.bind(("127.0.0.1", 0))
        self.srv.listen(1)
        self.port = self.srv.getsockname()[1]
        self.steps = 0
        self.heartbeats = 0
        self.gt_interval = None
        self.actuator_msgs = 0
        self.time_mismatch = 0
        self.flags_modes = set()
        self.steps_after_eof = 0
        self.error = None
        self.end = None

    def run(self):
        try:
            self._run()
        except Exception as e:  # reported by the test
            self.error = repr(e)

    def _run(self):
        self.srv.settimeout(15)
        conn, _ = self.srv.accept()
        conn.settimeout(15)
        mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        mav.robust_parsing = True
        k, extra = 0, 0
        t_usec = lambda: (k + 1) * self.step_us + extra  # noqa: E731

        def send(msg, corrupt=False):
            buf = bytearray(msg.pack(mav))
            mav.seq = (mav.seq + 1) % 256
            if corrupt:
                buf[-1] ^= 0xFF
            conn.sendall(bytes(buf))

        def send_step():
            p = self.plant
            if self.corrupt_at is not None and k == self.corrupt_at:
                send(mav.hil_gps_encode(t_usec(), 3, 0, 0, 0, 100, 100, 0, 0, 0, 0, 65535, 10), corrupt=True)
            ax, ay, az = p.specific_force()
            send(mav.hil_sensor_encode(t_usec(), ax, ay, az, p.p, p.q, p.r, 0.2, 0.0, 0.4,
                                       1013.25, 15.3, 0.0, 15.0, 0x1FFF, 0))
            if k % self.gps_every == 0:
                send(mav.hil_gps_encode(t_usec(), 3, 473977420, 85455940, 488000, 100, 100,
                                        int(p.V * 100), int(p.V * 100), 0, 0, 0, 10))
            if self.gt_interval is not None:
                send(mav.hil_state_quaternion_encode(t_usec(), p.quaternion(), p.p, p.q, p.r,
                                                     473977420, 85455940, 488000, int(p.V * 100), 0, 0,
                                                     int(p.V * 100), int(p.V * 100), 0, 0, 0))

        send_step()
        while True:
            try:
                data = conn.recv(65536)
            except (ConnectionResetError, socket.timeout):
                data = b""
            if not data:
                self.end = "eof"
                break
            for m in mav.parse_buffer(data) or []:
                t = m.get_type()
                if t == "HEARTBEAT":
                    self.heartbeats += 1
                elif t == "COMMAND_LONG" and m.command == 511 and int(m.param1) == 115:
                    self.gt_interval = m.param2
                elif t == "HIL_ACTUATOR_CONTROLS":
                    self.actuator_msgs += 1
                    self.flags_modes.add((m.flags, m.mode))
                    if m.time_usec != t_usec():
                        self.time_mismatch += 1
                    delta = self.map(list(m.controls))
                    self.plant.step(delta, self.step_us * 1e-6)
                    self.steps += 1
                    k += 1
                    if self.skip_at is not None and k == self.skip_at:
                        extra += self.step_us
                    try:
                        send_step()
                    except OSError:
                        self.end = "send_failed"
                        return
        conn.close()
        self.srv.close()


# ----------------------------------------------------------------------- fake ArduPilot bridge
class FakeArduBridge(threading.Thread):
    def __init__(self, table, drop_reply_at=None, answer_bad=False):
        super().__init__(daemon=True)
        self.map = Mapping(table)
        self.plant = CrudeAircraft()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.drop_reply_at, self.answer_bad = drop_reply_at, answer_bad
        self.bad, self.steps, self.repeats, self.packets = 0, 0, 0, 0
        self.last_frame = None
        self.last_reply = None
        self.stop = threading.Event()
        self.error = None
        self.dropped = False

    def reply(self):
        p = self.plant
        st = {"timestamp": self.steps * self.dt,
              "imu": {"gyro": [p.p, p.q, p.r], "accel_body": list(p.specific_force())},
              "position": [p.V * p.t, 0.0, -100.0], "velocity": [p.V, 0.0, 0.0],
              "quaternion": p.quaternion(), "airspeed": p.V}
        return ("\n" + json.dumps(st, separators=(",", ":")) + "\n").encode()

    def run(self):
        try:
            self._run()
        except Exception as e:
            self.error = repr(e)

    def _run(self):
        self.sock.settimeout(0.05)
        self.dt = None
        while not self.stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
            except socket.timeout:
                continue
            self.packets += 1
            if len(data) != 40 or struct.unpack_from("<H", data)[0] != 18458:
                self.bad += 1
                if self.answer_bad and self.last_reply:
                    self.sock.sendto(self.last_reply, addr)
                continue
            _, rate, fc = struct.unpack_from("<HHI", data)
            pwm = struct.unpack_from("<16H", data, 8)
            self.dt = 1.0 / rate
            if self.last_frame is None:
                pass  # first packet: the initial state
            elif fc == self.last_frame:
                self.repeats += 1
                self.sock.sendto(self.last_reply, addr)
                continue
            else:
                self.plant.step(self.map(list(pwm)), self.dt)
                self.steps += 1
            self.last_frame = fc
            self.last_reply = self.reply()
            if self.drop_reply_at is not None and fc == self.drop_reply_at and not self.dropped:
                self.dropped = True
                continue
            self.sock.sendto(self.last_reply, addr)
        self.sock.close()


# ----------------------------------------------------------------------------------- helpers
FAILS = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        FAILS.append(what)


def run_mock(script, args, timeout=60):
    cmd = [sys.executable, os.path.join(HERE, script), *args]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    lines = [ln for ln in p.stdout.splitlines() if ln.strip()]
    summary = json.loads(lines[-1]) if lines else {}
    check(len(lines) == 1, f"{script} {' '.join(args)}: exactly one stdout line ({len(lines)}; stderr: {p.stderr[-300:]!r})")
    return p.returncode, summary


def px4_table():
    return load_toml(os.path.join(SITL, "male-uav-px4.toml"))


def ap_table():
    return load_toml(os.path.join(SITL, "male-uav-ardupilot.toml"))


# ------------------------------------------------------------------------------------- tests
def test_tables_and_signs():
    man = load_toml(os.path.join(CASE, "manifest.toml"))
    der = load_toml(os.path.join(CASE, "derivatives.toml"))
    names = [c["name"] for c in man["controls"]]
    for label, tab in (("px4", px4_table()), ("ardupilot", ap_table())):
        check([s["name"] for s in tab["surface"]] == names, f"{label} table: surfaces are the case's {names}")
        check(all(s["min_rad"] < 0 < s["max_rad"] for s in tab["surface"]), f"{label} table: limits bracket 0")
        check(all(abs(s["min_rad"]) <= 0.349 + 1e-9 and s["max_rad"] <= 0.349 + 1e-9 for s in tab["surface"]),
              f"{label} table: limits within the plant's actuator limits (0.349 rad)")
    m_px4, m_ap = Mapping(px4_table()), Mapping(ap_table())

    def moments(delta):
        return [sum(der["control"][n][k] * delta[n] for n in SURFACES) for k in ("Cl_delta", "Cm_delta", "Cn_delta")]

    for axis, cmd in (("roll", (0.1, 0, 0)), ("pitch", (0, 0.1, 0)), ("yaw", (0, 0, 0.1))):
        i = ("roll", "pitch", "yaw").index(axis)
        u = mock_px4.px4_allocation(*cmd) + [0.5] + [0.0] * 11
        pwm = mock_ardupilot.ardupilot_outputs(*cmd, throttle=0.5)
        for label, d in (("px4", m_px4(u)), ("ardupilot", m_ap(pwm))):
            c = moments(d)
            check(c[i] > 0, f"{label}: a positive {axis} command gives a positive {('Cl', 'Cm', 'Cn')[i]} ({c[i]:+.4f})")
            # a pure command on one axis: the coupling into the others is the case's own small cross terms
            others = [abs(c[j]) for j in range(3) if j != i]
            # (the inverted V's ruddervators roll as they yaw: Cl_delta/Cn_delta = 0.26 in the case)
            check(max(others) < 0.3 * c[i], f"{label}: {axis} command mostly on its own axis ({c})")


def test_param_files_match_tables():
    px4 = open(os.path.join(SITL, "male-uav.px4-params")).read()
    params = dict(re.findall(r"^param set-default (\S+) (\S+)", px4, re.M))
    check([params.get(f"PWM_MAIN_FUNC{i}") for i in range(1, 6)] == ["201", "202", "203", "204", "101"],
          "px4 params: PWM_MAIN_FUNC1..5 = Servo 1..4, Motor 1 (the table's channels 0..4)")
    check(params.get("CA_SV_CS_COUNT") == "4" and params.get("CA_AIRFRAME") == "1", "px4 params: fixed wing, 4 surfaces")
    want = {"CA_SV_CS0_TRQ_R": -0.5, "CA_SV_CS1_TRQ_R": 0.5, "CA_SV_CS2_TRQ_P": 0.5, "CA_SV_CS2_TRQ_Y": -0.5,
            "CA_SV_CS3_TRQ_P": 0.5, "CA_SV_CS3_TRQ_Y": 0.5}
    check(all(float(params.get(k, "nan")) == v for k, v in want.items()),
          "px4 params: surface torques have the signs of mock_px4.px4_allocation")
    # the allocation's signs are those torques: u_i proportional to the torque column
    for cmd, key in (((1, 0, 0), "TRQ_R"), ((0, 1, 0), "TRQ_P"), ((0, 0, 1), "TRQ_Y")):
        u = mock_px4.px4_allocation(*[0.1 * x for x in cmd])
        col = [float(params.get(f"CA_SV_CS{i}_{key}", 0.0)) for i in range(4)]
        check(all((ui > 0) == (ci > 0) and (ui < 0) == (ci < 0) for ui, ci in zip(u, col)),
              f"px4 params: mock allocation of a unit {key} follows CA_SV_CS*_{key} {col}")
    ap = {}
    for ln in open(os.path.join(SITL, "male-uav.ardupilot.parm")):
        ln = ln.split("#", 1)[0].strip()
        if ln:
            k, v = ln.replace(",", " ").split()[:2]
            ap[k] = float(v)
    check([ap.get(f"SERVO{i}_FUNCTION") for i in range(1, 6)] == [4, 4, 80, 79, 70],
          "ardupilot parm: SERVO1..5_FUNCTION = aileron, aileron, VTailRight, VTailLeft, throttle")
    check(all(ap.get(f"SERVO{i}_REVERSED") == 0 for i in range(1, 5)), "ardupilot parm: surfaces not reversed")
    cal = {p["channel"]: (p["min_us"], p["trim_us"], p["max_us"]) for p in ap_table()["pwm"]}
    check(all(cal[i - 1] == (ap[f"SERVO{i}_MIN"], ap[f"SERVO{i}_TRIM"], ap[f"SERVO{i}_MAX"]) for i in range(1, 5)),
          "ardupilot parm: SERVO1..4 MIN/TRIM/MAX = the table's [[pwm]] calibration")
    check(ap_table()["throttle"]["channel"] == 4 and cal[4][0] == ap["SERVO5_MIN"] and cal[4][2] == ap["SERVO5_MAX"],
          "ardupilot parm: SERVO5 (throttle) MIN/MAX = the table's [throttle] channel 4 calibration")
    check(px4_table()["throttle"]["channel"] == 4, "px4 table: [throttle] on channel 4 (Motor 1)")
    trim = mock_px4.SpeedHold().trim
    check(float(params.get("FW_THR_TRIM", "nan")) == trim and ap.get("TRIM_THROTTLE") == round(100 * trim),
          f"FW_THR_TRIM / TRIM_THROTTLE = the mocks' trim throttle {trim}")
    check(ap.get("MIXING_GAIN") == mock_ardupilot.MIXING_GAIN, "ardupilot parm: MIXING_GAIN = the mock's")
    check(ap.get("SIM_RATE_HZ") == 250, "ardupilot parm: SIM_RATE_HZ 250 (frame_rate of the mock)")


def test_px4_normal():
    fb = FakePx4Bridge(px4_table())
    fb.start()
    with tempfile.TemporaryDirectory() as td:
        log = os.path.join(td, "px4.csv")
        code, s = run_mock("mock_px4.py", ["--port", str(fb.port), "--duration-s", "4", "--log", log])
        fb.join(10)
        rows = open(log).read().splitlines()
    check(fb.error is None, f"px4 fake bridge ran without error ({fb.error})")
    check(code == 0 and s.get("ok") is True and s.get("stopped") == "duration", f"px4: exit 0, ran to duration ({code}, {s.get('stopped')})")
    check(s.get("hil_sensor") == 1000 and fb.actuator_msgs == 1000 and fb.steps == 1000,
          f"px4: 1000 HIL_SENSOR in 4 s, one HIL_ACTUATOR_CONTROLS each ({s.get('hil_sensor')}, {fb.actuator_msgs})")
    check(s.get("time_usec_diffs") == [4000] and s.get("time_usec_first") == 4000, "px4: time_usec = (k+1)*4000")
    check(fb.time_mismatch == 0, "px4: each HIL_ACTUATOR_CONTROLS carries its sensor's time_usec")
    check(fb.flags_modes == {(1, 160)}, f"px4: flags 1 (lockstep), mode 128|32 ({fb.flags_modes})")
    check(fb.gt_interval == 5000, "px4: asked for HIL_STATE_QUATERNION at 5000 us")
    check(fb.heartbeats == 5, f"px4: a HEARTBEAT at connect and each simulated second ({fb.heartbeats})")
    check(s.get("hil_gps") == 40 and s.get("hil_gps_intervals_us") == [100000], "px4: 40 HIL_GPS at 10 Hz")
    check(s.get("hil_state_quaternion", 0) >= 998, f"px4: ground truth after each sensor ({s.get('hil_state_quaternion')})")
    check(s.get("decode_errors") == 0, "px4: no decode errors")
    check(s.get("attitude_source_first") == "gyro", "px4: the first sample falls back to accelerometer/gyro")
    check(abs(s.get("pitch_ref", 9) - math.radians(2.0)) < 1e-3, f"px4: pitch reference = trim pitch ({s.get('pitch_ref')})")
    check(len(rows) == 1001, "px4: one CSV row per HIL_SENSOR")
    check(abs(fb.plant.phi) < 0.01 and abs(fb.plant.r) < 0.01, f"px4: roll and yaw rate held (phi {fb.plant.phi:.4f}, r {fb.plant.r:.4f})")
    check(abs(fb.plant.theta - math.radians(2.0)) < 0.01, f"px4: pitch held ({fb.plant.theta:.4f})")
    check(0.0999 <= s.get("max_abs_roll", 0) < 0.11, f"px4: max |roll| is the initial 0.1 ({s.get('max_abs_roll')})")


def test_px4_exit_after():
    fb = FakePx4Bridge(px4_table())
    fb.start()
    code, s = run_mock("mock_px4.py", ["--port", str(fb.port), "--duration-s", "5", "--exit-after-s", "0.5"])
    fb.join(10)
    check(code == 0 and s.get("stopped") == "exit_after", f"px4 exit-after: exit 0, stopped on request ({code}, {s.get('stopped')})")
    check(s.get("actuator_controls_sent") == 124 and fb.steps == 124 and s.get("hil_sensor") == 125,
          f"px4 exit-after: answered up to 0.496 s, the bridge stepped no more ({s.get('actuator_controls_sent')}, {fb.steps})")
    check(fb.end in ("eof", "send_failed"), f"px4 exit-after: the bridge saw the connection end ({fb.end})")


def test_px4_bad_bridge():
    fb = FakePx4Bridge(px4_table(), skip_at=50, corrupt_at=60)
    fb.start()
    code, s = run_mock("mock_px4.py", ["--port", str(fb.port), "--duration-s", "1"])
    fb.join(10)
    check(code == 1 and s.get("ok") is False, f"px4 bad bridge: exit 1 ({code})")
    check(s.get("time_usec_diffs") == [4000, 8000], f"px4 bad bridge: the skipped step is reported ({s.get('time_usec_diffs')})")
    check(s.get("decode_errors", 0) >= 1, f"px4 bad bridge: the corrupted frame is a decode error ({s.get('decode_errors')})")


def test_px4_connect_timeout():
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    t0 = time.monotonic()
    code, s = run_mock("mock_px4.py", ["--port", str(port), "--connect-timeout-s", "0.5"])
    check(code == 2 and s.get("stopped") == "connect_timeout" and time.monotonic() - t0 < 10,
          f"px4: no bridge -> exit 2 after the connect timeout ({code}, {s.get('stopped')})")


def test_ardupilot_normal():
    fb = FakeArduBridge(ap_table())
    fb.start()
    with tempfile.TemporaryDirectory() as td:
        log = os.path.join(td, "ap.csv")
        code, s = run_mock("mock_ardupilot.py", ["--port", str(fb.port), "--duration-s", "4", "--log", log,
                                                 "--bad-packets", "4", "--duplicate-every", "50"])
        rows = open(log).read().splitlines()
    fb.stop.set()
    fb.join(5)
    check(fb.error is None, f"ardupilot fake bridge ran without error ({fb.error})")
    check(code == 0 and s.get("ok") is True and s.get("stopped") == "duration", f"ardupilot: exit 0, ran to duration ({code})")
    check(s.get("frames_sent") == 1001 and fb.steps == 1000, f"ardupilot: frames 0..1000, 1000 steps ({s.get('frames_sent')}, {fb.steps})")
    check(s.get("timestamp_first") == 0.0 and s.get("timestamp_errors") == 0 and s.get("timestamp_diffs") == [0.004],
          f"ardupilot: timestamps k/250 ({s.get('timestamp_diffs')})")
    check(fb.bad == 4 and s.get("bad_packets_sent") == 4, f"ardupilot: 4 malformed packets dropped ({fb.bad})")
    check(s.get("duplicates_sent") == 20 and fb.repeats == 20 and s.get("duplicate_mismatch") == 0,
          f"ardupilot: repeats answered identically without a step ({fb.repeats})")
    check(s.get("stale_replies") == 0 and s.get("resends") == 0, "ardupilot: no stale replies, no resends")
    check(len(rows) == 1002, "ardupilot: one CSV row per reply")
    check(abs(fb.plant.phi) < 0.01 and abs(fb.plant.r) < 0.01 and abs(fb.plant.theta - math.radians(2)) < 0.01,
          f"ardupilot: attitude held (phi {fb.plant.phi:.4f}, theta {fb.plant.theta:.4f}, r {fb.plant.r:.4f})")


def test_ardupilot_lost_reply():
    fb = FakeArduBridge(ap_table(), drop_reply_at=10)
    fb.start()
    code, s = run_mock("mock_ardupilot.py", ["--port", str(fb.port), "--duration-s", "0.2", "--resend-s", "0.2"])
    fb.stop.set()
    fb.join(5)
    check(code == 0 and s.get("resends", 0) >= 1 and fb.repeats >= 1,
          f"ardupilot: a lost reply -> the same frame re-sent, answered ({code}, resends {s.get('resends')})")


def test_ardupilot_exit_after():
    fb = FakeArduBridge(ap_table())
    fb.start()
    code, s = run_mock("mock_ardupilot.py", ["--port", str(fb.port), "--duration-s", "5", "--exit-after-s", "0.5"])
    time.sleep(0.3)
    fb.stop.set()
    fb.join(5)
    check(code == 0 and s.get("stopped") == "exit_after" and s.get("frames_sent") == 125 and fb.steps == 124,
          f"ardupilot exit-after: frames 0..124, no step after ({s.get('frames_sent')}, {fb.steps})")


def test_ardupilot_answers_bad_packets():
    fb = FakeArduBridge(ap_table(), answer_bad=True)
    fb.start()
    code, s = run_mock("mock_ardupilot.py", ["--port", str(fb.port), "--duration-s", "0.2", "--bad-packets", "3"])
    fb.stop.set()
    fb.join(5)
    check(code == 1 and s.get("stale_replies", 0) >= 2, f"ardupilot: a bridge answering bad packets fails the check ({code}, {s.get('stale_replies')})")


def main():
    tests = [test_tables_and_signs, test_param_files_match_tables, test_px4_normal, test_px4_exit_after,
             test_px4_bad_bridge, test_px4_connect_timeout, test_ardupilot_normal, test_ardupilot_lost_reply,
             test_ardupilot_exit_after, test_ardupilot_answers_bad_packets]
    for t in tests:
        print(f"--- {t.__name__}")
        try:
            t()
        except Exception as e:  # a crash is a failure, the others still run
            check(False, f"{t.__name__} raised {e!r}")
    print(f"{len(FAILS)} failure(s)")
    return 1 if FAILS else 0


if __name__ == "__main__":
    sys.exit(main())
