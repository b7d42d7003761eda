//! `aeroplant px4`: the simulator end of PX4's `simulator_mavlink` interface (MAVLink 2 over
//! TCP), in lockstep with PX4 and with the plant.
//!
//! # Message flow
//! * The bridge is the TCP server (127.0.0.1:[`crate::defaults::PX4_PORT`] by default); PX4
//!   connects. PX4 sends HEARTBEATs and, once, COMMAND_LONG MAV_CMD_SET_MESSAGE_INTERVAL for
//!   HIL_STATE_QUATERNION (its ground truth).
//! * The bridge sends the first HIL_SENSOR (the plant's state at the start) at once, then for
//!   each HIL_ACTUATOR_CONTROLS: map the controls to surface deflections about trim, step the
//!   plant one autopilot step ([`crate::defaults::PX4_STEP_US`], the plant's dt underneath),
//!   send the next HIL_SENSOR. The k-th HIL_SENSOR (k = 0, 1, …) carries
//!   `time_usec = (k + 1) · step`: PX4's lockstep clock advances by exactly one step per
//!   message. `fields_updated` = all (accelerometer, gyroscope, magnetometer, barometer,
//!   differential pressure), with seeded noise ([`aeroplant_sitl::sensors`]).
//! * HIL_GPS every [`crate::defaults::PX4_GPS_EVERY`] steps, right after that step's
//!   HIL_SENSOR, same time; HIL_STATE_QUATERNION after every HIL_SENSOR once PX4 asked for it.
//! * An HIL_ACTUATOR_CONTROLS when no step is awaited (a duplicate), a frame with a bad
//!   checksum, an unknown message, garbage bytes or controls that are not finite are dropped and
//!   counted; the plant is not stepped for them (non-finite controls: the step goes on with the
//!   last good deflections).
//! * PX4 gone (the connection closed, or nothing for the idle timeout): the bridge stops
//!   stepping; the plant keeps its state (lockstep waits for the next command).

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use aeroplant_proto::client::Transport;
use aeroplant_sitl::mavlink::{fields_updated, Decoder, DecoderStats, Message, Sender, MAX_FRAME_LEN};
use aeroplant_sitl::px4::{Px4Event, Px4Link, SensorClock};
use aeroplant_sitl::sensors::{GroundTruth, SensorConfig, Sensors};
use anyhow::{anyhow, Context, Result};

use super::{SurfaceMap, Vehicle};

/// What `aeroplant px4` runs with.
#[derive(Debug, Clone)]
pub struct Px4Settings {
    pub host: String,
    pub port: u16,
    pub step_us: u64,
    pub gps_every: u64,
    pub idle_timeout: Duration,
    /// Stop after this much simulated time (None: until PX4 goes or SIGINT).
    pub duration_s: Option<f64>,
    pub sensors: SensorConfig,
}

/// How a run ended and what it counted.
#[derive(Debug, Clone, Default)]
pub struct Px4Report {
    pub steps: u64,
    pub sim_s: f64,
    pub wall_s: f64,
    pub end: String,
    pub decoder: DecoderStats,
    /// HIL_ACTUATOR_CONTROLS that arrived when no step was awaited.
    pub duplicates: u64,
    /// HIL_ACTUATOR_CONTROLS with non-finite controls.
    pub rejected_controls: u64,
    pub heartbeats: u64,
    pub ground_truth_sent: u64,
    pub gps_sent: u64,
}

struct Out {
    sender: Sender,
    buf: [u8; MAX_FRAME_LEN],
}

impl Out {
    fn send(&mut self, s: &mut TcpStream, m: &Message) -> Result<()> {
        let n = self.sender.encode(m, &mut self.buf).map_err(|e| anyhow!("{e}"))?;
        s.write_all(&self.buf[..n]).context("sending to PX4")
    }
}

fn accept(l: &TcpListener, stop: &AtomicBool, idle: Duration) -> Result<Option<(TcpStream, SocketAddr)>> {
    l.set_nonblocking(true)?;
    let t0 = Instant::now();
    loop {
        match l.accept() {
            Ok((s, a)) => {
                s.set_nonblocking(false)?;
                return Ok(Some((s, a)));
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                if stop.load(Ordering::Relaxed) || t0.elapsed() > idle {
                    return Ok(None);
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            Err(e) => return Err(e).context("accepting PX4's connection"),
        }
    }
}

/// HIL_SENSOR at `time_usec` from the vehicle's truth, HIL_GPS when due, HIL_STATE_QUATERNION
/// when asked for.
#[allow(clippy::too_many_arguments)]
fn send_state<T: Transport>(
    v: &Vehicle<T>,
    s: &Px4Settings,
    stream: &mut TcpStream,
    out: &mut Out,
    sensors: &mut Sensors,
    rep: &mut Px4Report,
    ground_truth: bool,
    time_usec: u64,
) -> Result<()> {
    let t = v.truth();
    let r = sensors.sample(&t.sensor_truth());
    out.send(stream, &Message::HilSensor(r.hil_sensor(time_usec, 0, fields_updated::ALL)))?;
    let pos = v.home.geodetic(t.kin.pos_ned_m);
    if v.steps.is_multiple_of(s.gps_every) {
        let fix = sensors.gps(pos, t.kin.vel_ned_m_s);
        out.send(stream, &Message::HilGps(fix.hil_gps(time_usec, 0)))?;
        rep.gps_sent += 1;
    }
    if ground_truth {
        let gt = GroundTruth {
            quat_ned_frd: t.kin.quat_ned_frd,
            rates_frd_rad_s: t.rates_frd_rad_s,
            position: pos,
            vel_ned_m_s: t.kin.vel_ned_m_s,
            ias_m_s: t.airspeed_m_s * (t.density_kg_m3 / crate::disturbance::isa::ISA_RHO0_KG_M3).sqrt(),
            tas_m_s: t.airspeed_m_s,
            specific_force_frd_m_s2: t.imu_specific_force_frd_m_s2,
        };
        out.send(stream, &Message::HilStateQuaternion(gt.hil_state_quaternion(time_usec)))?;
        rep.ground_truth_sent += 1;
    }
    Ok(())
}

/// Serves one PX4 connection (module doc); `ready` gets the listening address.
pub fn run<T: Transport>(
    v: &mut Vehicle<T>,
    map: &mut SurfaceMap,
    s: &Px4Settings,
    stop: &AtomicBool,
    ready: impl FnOnce(SocketAddr),
) -> Result<Px4Report> {
    let listener =
        TcpListener::bind((s.host.as_str(), s.port)).with_context(|| format!("binding {}:{}", s.host, s.port))?;
    ready(listener.local_addr()?);
    let mut rep = Px4Report::default();
    let Some((mut stream, _peer)) = accept(&listener, stop, s.idle_timeout)? else {
        rep.end = "no PX4 connected".into();
        return Ok(rep);
    };
    stream.set_nodelay(true)?;
    stream.set_read_timeout(Some(Duration::from_millis(50)))?;
    let t_wall = Instant::now();
    let mut dec = Decoder::new();
    let mut link = Px4Link::new();
    let mut out = Out { sender: Sender::new(1, 1), buf: [0; MAX_FRAME_LEN] };
    let mut clock = SensorClock::new(s.step_us as f64 * 1e-6, s.step_us);
    let mut sensors = Sensors::new(s.sensors);
    let mut about_trim = vec![0.0; v.info().surfaces.len()];
    let mut buf = [0u8; 4096];
    let mut frames = Vec::with_capacity(16);
    let mut ground_truth = false;
    let mut last_rx = Instant::now();

    let mut sent_usec = clock.tick();
    // PX4 gone while the bridge writes to it ends the run as a closed connection does.
    let gone = |e: &anyhow::Error| {
        e.root_cause().downcast_ref::<std::io::Error>().is_some_and(|io| {
            matches!(io.kind(), ErrorKind::ConnectionReset | ErrorKind::BrokenPipe | ErrorKind::ConnectionAborted)
        })
    };
    if let Err(e) = send_state(v, s, &mut stream, &mut out, &mut sensors, &mut rep, ground_truth, sent_usec) {
        if !gone(&e) {
            return Err(e);
        }
        rep.end = "PX4 reset the connection".into();
        return Ok(rep);
    }
    rep.end = 'run: loop {
        if stop.load(Ordering::Relaxed) {
            break "stopped (signal)".to_string();
        }
        if let Some(d) = s.duration_s {
            if v.truth().t_s >= d - 1e-9 {
                break format!("duration {d} s reached");
            }
        }
        let n = match stream.read(&mut buf) {
            Ok(0) => break "PX4 closed the connection".to_string(),
            Ok(n) => n,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                if last_rx.elapsed() > s.idle_timeout {
                    break format!("nothing from PX4 for {:.1} s", s.idle_timeout.as_secs_f64());
                }
                continue;
            }
            Err(e) if e.kind() == ErrorKind::ConnectionReset => break "PX4 reset the connection".to_string(),
            Err(e) => return Err(e).context("reading from PX4"),
        };
        last_rx = Instant::now();
        frames.clear();
        dec.feed(&buf[..n], |ev| {
            if let Ok(f) = ev {
                frames.push(f);
            }
        });
        for f in &frames {
            match link.handle(f) {
                Px4Event::GroundTruthRequested { .. } => ground_truth = true,
                // The answer to the HIL_SENSOR just sent carries its time (PX4's lockstep clock);
                // an older time is a duplicate or a late answer: dropped, counted.
                Px4Event::Actuators { time_usec, controls, .. } if time_usec >= sent_usec => {
                    if map.px4(&controls, &mut about_trim).is_err() {
                        rep.rejected_controls += 1;
                    }
                    v.step(&about_trim)?;
                    sent_usec = clock.tick();
                    if let Err(e) =
                        send_state(v, s, &mut stream, &mut out, &mut sensors, &mut rep, ground_truth, sent_usec)
                    {
                        if gone(&e) {
                            break 'run "PX4 reset the connection".to_string();
                        }
                        return Err(e);
                    }
                }
                Px4Event::Actuators { .. } => rep.duplicates += 1,
                _ => {}
            }
        }
    };
    rep.steps = v.steps;
    rep.sim_s = v.truth().t_s;
    rep.wall_s = t_wall.elapsed().as_secs_f64();
    rep.decoder = dec.stats();
    rep.heartbeats = link.heartbeats;
    Ok(rep)
}
