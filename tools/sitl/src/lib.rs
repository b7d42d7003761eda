//! Groundwork of aeroplant's software-in-the-loop bridges to PX4 and ArduPilot: everything
//! that turns the plant's outputs into what an autopilot reads, and an autopilot's outputs into
//! surface deflections, with no I/O of its own.
//!
//! # What this crate owns
//!
//! | module | owns | sources |
//! |---|---|---|
//! | [`mavlink`] | MAVLink 2 framing (CRC-16/MCRF4XX, CRC_EXTRA, payload truncation, sequence numbers), a streaming decoder for a TCP byte stream, and the six messages of PX4's simulator interface | MAVLink `common.xml` and the MAVLink 2 serialization rules; PX4's `simulator_mavlink` module |
//! | [`px4`] | PX4's frames classified (heartbeat, ground-truth request, actuator outputs with the armed and lockstep flags, restarts) and the HIL_SENSOR clock | PX4's `simulator_mavlink` module |
//! | [`ardupilot`] | ArduPilot's SITL JSON backend: the binary servo packet, the frame-count bookkeeping, the JSON state reply | ArduPilot's `libraries/SITL/examples/JSON/readme.md` and `SIM_JSON` |
//! | [`kinematics`] | nonlinear rigid-body kinematics over a flat-earth NED frame about a home point, Euler angles ↔ quaternion, NED → geodetic with WGS-84 radii of curvature | WGS-84 (NIMA TR8350.2) |
//! | [`sensors`] | IMU (FRD), barometer, differential pressure, magnetometer and GPS fix from the plant's truth, with seeded white noise and constant biases | MAVLink `HIL_SENSOR` / `HIL_GPS` units; WMM2025 for the default field |
//! | [`mapping`] | autopilot outputs (PX4's −1…1 controls, ArduPilot's PWM in µs) → named surface deflections in rad, with mixing and limits | the male-uav case's `[[controls]]` |
//!
//! # Frames and units
//!
//! Body axes are FRD (x forward, y to starboard, z down), the body axes of aeroplant's cases
//! (so the plant's sensor outputs need no rotation, only the trim reading added back:
//! [`sensors::plant_specific_force_frd`]). The earth frame is NED about the home point. The
//! attitude quaternion `[w, x, y, z]` rotates body components into NED components
//! (`v_ned = R(q) v_frd`), the convention of MAVLink's `HIL_STATE_QUATERNION` and of
//! ArduPilot's JSON `quaternion`. Angles are in rad and SI units everywhere, except in the
//! MAVLink message structs, whose fields carry MAVLink's own units (documented per field).
//!
//! Every error is one line that names the message, field, channel or value.

pub mod ardupilot;
pub mod kinematics;
pub mod mapping;
pub mod mavlink;
pub mod px4;
pub mod sensors;

// The notes below are for the bridges that use this crate; they are what the modules' sources
// say about the two autopilots' simulator interfaces.

/// What the PX4 and ArduPilot bridges must do with these pieces.
///
/// # PX4 (`simulator_mavlink`, MAVLink 2 over TCP)
///
/// * The simulator is the TCP **server** (port 4560 by default, 4560 + instance for several
///   vehicles); PX4 connects as a client, retrying until the server accepts.
/// * [`px4::Px4Link`] classifies what PX4 sends and [`px4::SensorClock`] stamps the
///   HIL_SENSOR messages; [`sensors::Sensors`] and [`sensors::GroundTruth`] fill them.
/// * Right after connecting PX4 sends a HEARTBEAT (autopilot 12) and a COMMAND_LONG
///   MAV_CMD_SET_MESSAGE_INTERVAL (511) with param1 = 115 (HIL_STATE_QUATERNION) and
///   param2 = 5000 µs, i.e. it asks for ground truth at 200 Hz; no COMMAND_ACK is needed and
///   HIL_STATE_QUATERNION is optional (PX4 only republishes it as ground truth).
/// * Lockstep: PX4's clock is the `time_usec` of the HIL_SENSOR with `id` 0; each such
///   message advances PX4's clock and lets it run one cycle. The simulator must start sending
///   HIL_SENSOR on its own as soon as PX4 is connected (PX4 sends no actuator output before it
///   has sensor data), then, once the first HIL_ACTUATOR_CONTROLS has arrived, alternate: wait
///   for HIL_ACTUATOR_CONTROLS, step the plant by dt, send HIL_SENSOR (time_usec + dt, strictly
///   increasing) and, at its own rate, HIL_GPS. Common choices: dt = 4 ms (250 Hz), GPS at
///   10 Hz. HIL_ACTUATOR_CONTROLS.flags bit 0 tells the simulator that PX4 runs lockstep;
///   `mode` has bit 128 while armed, and all controls are 0 while disarmed.
/// * HIL_SENSOR.fields_updated: PX4 takes a sensor only when every bit of its group is set
///   ([`mavlink::fields_updated`]: ACCEL 0x7, GYRO 0x38, MAG 0x1C0, BARO 0x1A00 — abs_pressure,
///   pressure_alt and temperature — DIFF_PRESS 0x400; all: 0x1FFF). The temperature is read only
///   with the BARO group. `abs_pressure` and `diff_pressure` are in hPa (PX4 multiplies by 100).
///   `id` selects the sensor instance; only id 0 drives the clock.
/// * Noise: PX4's sensor validators flag a value that repeats exactly as stale, so send the
///   noisy readings of [`sensors::Sensors`], not the bare truth.
/// * HIL_GPS: PX4 uses `lat`/`lon` (degE7), `alt` (mm, as both MSL and ellipsoid altitude),
///   `eph`/`epv` as metres × 100, `vel`/`vn`/`ve`/`vd` (cm/s), `cog` (cdeg, 65535 unknown),
///   `fix_type` and `satellites_visible`; `id` selects the receiver instance.
/// * HIL_ACTUATOR_CONTROLS.controls are PX4's simulated actuator outputs after its control
///   allocation (servos −1…1, motors 0…1), in the order of the output functions configured in
///   PX4; map them with [`mapping`] (`input = "px4"`).
///
/// # ArduPilot (SITL JSON backend, UDP)
///
/// * ArduPilot runs with `--model JSON:<backend ip>` and sends its servo packet by UDP to port
///   9002 of the backend ([`ardupilot::DEFAULT_PORT`]); the backend answers to the packet's
///   source address and port, one JSON state per packet ([`ardupilot::JsonState`]).
/// * Lockstep by default: ArduPilot waits for the answer; when none comes it re-sends the same
///   packet (same frame_count) after a timeout. Answer a repeat with the last state without
///   stepping, reset on a frame-count step back ([`ardupilot::FrameTracker`]). `frame_rate` is
///   the time step ArduPilot asks for (SIM_RATE_HZ); the plant may keep its own dt, since the
///   `timestamp` it sends is what advances ArduPilot's clock.
/// * ArduPilot derives GPS, barometer and magnetometer itself from `position`, `velocity`,
///   the attitude and its home, and adds its own noise (SIM_* parameters); the backend sends
///   only the kinematic truth, the specific force and the rates (FRD), and optionally the
///   airspeed. This crate's sensor models are for PX4.
/// * The PWM channels follow ArduPilot's SERVOn_FUNCTION (channel k is SERVO(k+1)); map them
///   with [`mapping`] (`input = "pwm"`, trims from SERVOn_TRIM).
pub mod bridge_notes {}
