#!/usr/bin/env python3
"""Golden MAVLink 2 frames for the aeroplant-sitl codec, made by pymavlink 2.4.50.

Writes mavlink_v2.json next to this script: every vector names the message, the sender
(sys_id, comp_id, seq), the field values (MAVLink field names; floats already rounded to
float32, so the JSON value is the exact wire value) and the frame as hex. The Rust tests
(tests/mavlink_golden.rs) encode the same values and must produce the same bytes, and
decode the bytes back to the same values.

    python gen_golden.py           # (re)write mavlink_v2.json
    python gen_golden.py --check   # regenerate in memory, compare with the committed file
"""

import argparse
import json
import struct
import sys
from pathlib import Path

import pymavlink
from pymavlink.dialects.v20 import common as mavlink

PYMAVLINK_VERSION = "2.4.50"
OUT = Path(__file__).with_name("mavlink_v2.json")


def f32(x):
    """The float32 nearest to x, as the Python float of the same value."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


def f32s(xs):
    return [f32(x) for x in xs]


# (name, message, sys_id, comp_id, seq, fields, mavlink1)
VECTORS = [
    (
        "heartbeat_px4",
        "HEARTBEAT",
        1, 1, 0,
        dict(type=1, autopilot=12, base_mode=129, custom_mode=0x00040000, system_status=4, mavlink_version=3),
        False,
    ),
    (
        "heartbeat_all_zero_truncated",
        "HEARTBEAT",
        1, 0, 255,
        dict(type=0, autopilot=0, base_mode=0, custom_mode=0, system_status=0, mavlink_version=0),
        False,
    ),
    (
        "command_long_set_message_interval",
        "COMMAND_LONG",
        1, 1, 3,
        dict(target_system=0, target_component=0, command=511, confirmation=0,
             param1=f32(115.0), param2=f32(5000.0), param3=0.0, param4=0.0, param5=0.0, param6=0.0, param7=0.0),
        False,
    ),
    (
        "command_long_all_params",
        "COMMAND_LONG",
        255, 190, 77,
        dict(target_system=1, target_component=1, command=400, confirmation=2,
             param1=f32(1.0), param2=f32(21196.0), param3=f32(-0.125), param4=f32(3.0e-7),
             param5=f32(-47.397742), param6=f32(8.545594), param7=f32(488.25)),
        False,
    ),
    (
        "hil_actuator_controls_armed_lockstep",
        "HIL_ACTUATOR_CONTROLS",
        1, 1, 42,
        dict(time_usec=123456789012, controls=f32s([0.1, -0.25, 0.5, -1.0, 1.0, 0.0, 0.333333, -0.75,
                                                    0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
             mode=129, flags=1),
        False,
    ),
    (
        "hil_actuator_controls_disarmed_truncated",
        "HIL_ACTUATOR_CONTROLS",
        1, 1, 200,
        dict(time_usec=4000, controls=[0.0] * 16, mode=0, flags=0),
        False,
    ),
    (
        "hil_sensor_all_fields",
        "HIL_SENSOR",
        1, 200, 7,
        dict(time_usec=1_000_004_000,
             xacc=f32(0.6125), yacc=f32(-0.0421), zacc=f32(-9.79361),
             xgyro=f32(0.00123), ygyro=f32(-0.0456), zgyro=f32(0.25),
             xmag=f32(0.2151), ymag=f32(0.0132), zmag=f32(0.4334),
             abs_pressure=f32(955.7128), diff_pressure=f32(3.9837), pressure_alt=f32(488.1),
             temperature=f32(11.85), fields_updated=0x1FFF, id=1),
        False,
    ),
    (
        "hil_sensor_id0_truncated",
        "HIL_SENSOR",
        1, 200, 8,
        dict(time_usec=4000,
             xacc=f32(0.0), yacc=f32(0.0), zacc=f32(-9.80665),
             xgyro=0.0, ygyro=0.0, zgyro=0.0, xmag=0.0, ymag=0.0, zmag=0.0,
             abs_pressure=f32(1013.25), diff_pressure=0.0, pressure_alt=0.0,
             temperature=f32(15.0), fields_updated=0x3F, id=0),
        False,
    ),
    (
        "hil_gps_with_extensions",
        "HIL_GPS",
        1, 200, 9,
        dict(time_usec=1_000_004_000, fix_type=3, lat=473977420, lon=85455940, alt=488123,
             eph=30, epv=40, vel=2513, vn=1777, ve=-1777, vd=-25, cog=13500, satellites_visible=12,
             id=1, yaw=27000),
        False,
    ),
    (
        "hil_gps_southern_west_truncated",
        "HIL_GPS",
        1, 200, 10,
        dict(time_usec=2_500_000, fix_type=3, lat=-353632610, lon=-1491652300, alt=-12000,
             eph=65535, epv=65535, vel=65535, vn=-32768, ve=32767, vd=0, cog=65535, satellites_visible=255,
             id=0, yaw=0),
        False,
    ),
    (
        "hil_state_quaternion",
        "HIL_STATE_QUATERNION",
        1, 200, 11,
        dict(time_usec=987654321, attitude_quaternion=f32s([0.9238795, 0.0, 0.0, 0.3826834]),
             rollspeed=f32(0.01), pitchspeed=f32(-0.02), yawspeed=f32(0.35),
             lat=473977420, lon=85455940, alt=588000,
             vx=1768, vy=1768, vz=-50, ind_airspeed=2400, true_airspeed=2500,
             xacc=12, yacc=-340, zacc=-1000),
        False,
    ),
    (
        "heartbeat_mavlink1",
        "HEARTBEAT",
        1, 1, 5,
        dict(type=1, autopilot=12, base_mode=0, custom_mode=0, system_status=3, mavlink_version=3),
        True,
    ),
]


def message_class(name):
    return getattr(mavlink, "MAVLink_%s_message" % name.lower())


def make():
    vectors = []
    for name, msg_name, sys_id, comp_id, seq, fields, v1 in VECTORS:
        mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=comp_id)
        mav.seq = seq
        msg = message_class(msg_name)(**fields)
        frame = msg.pack(mav, force_mavlink1=v1)
        vectors.append(
            dict(
                name=name,
                message=msg_name,
                id=msg.id,
                crc_extra=msg.crc_extra,
                mavlink1=v1,
                sys_id=sys_id,
                comp_id=comp_id,
                seq=seq,
                fields=fields,
                hex=frame.hex(),
            )
        )
    return dict(
        generator="tools/sitl/tests/golden/gen_golden.py with pymavlink %s (dialect common, MAVLink 2)" % PYMAVLINK_VERSION,
        vectors=vectors,
    )


def render(doc):
    return json.dumps(doc, indent=1, sort_keys=False) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="compare with the committed file instead of writing it")
    args = ap.parse_args()
    if pymavlink.__version__ != PYMAVLINK_VERSION:
        print("pymavlink %s is installed; the vectors are made with %s" % (pymavlink.__version__, PYMAVLINK_VERSION),
              file=sys.stderr)
        return 2
    text = render(make())
    if args.check:
        committed = OUT.read_text() if OUT.exists() else ""
        if committed != text:
            print("%s differs from what pymavlink %s makes; run gen_golden.py" % (OUT.name, PYMAVLINK_VERSION),
                  file=sys.stderr)
            return 1
        print("%s: %d vectors match" % (OUT.name, len(make()["vectors"])))
        return 0
    OUT.write_text(text)
    print("wrote %s (%d vectors)" % (OUT, len(make()["vectors"])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
