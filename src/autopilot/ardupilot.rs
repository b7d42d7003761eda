//! `aeroplant ardupilot`: the physics backend of ArduPilot's SITL JSON interface (UDP), in
//! lockstep with ArduPilot and with the plant.
//!
//! # Message flow
//! * The bridge binds a UDP socket (127.0.0.1:[`crate::defaults::ARDUPILOT_PORT`] by default);
//!   ArduPilot (`--model JSON`) sends its binary servo packet there (magic 18458 with 16 PWM
//!   channels or 29569 with 32, `frame_rate`, `frame_count`) and waits for one JSON state in
//!   reply, framed by newlines ([`aeroplant_sitl::ardupilot::JsonState`]).
//! * The first packet is answered with the plant's state at the start (`timestamp` 0); each
//!   new frame maps the PWM outputs to surface deflections about trim, steps the plant by
//!   1/`frame_rate` (the plant's dt underneath; the rate must be a whole number of plant steps)
//!   and answers with `timestamp` = the sim time after the step, so ArduPilot's clock advances
//!   by exactly one frame per packet. A repeated `frame_count` (ArduPilot re-sends after a
//!   timeout) gets the last reply again without a step; a `frame_count` that goes back
//!   (ArduPilot restarted) resets the plant and the kinematics.
//! * The reply: `imu.gyro` and `imu.accel_body` (FRD, the plant's IMU), `position` and
//!   `velocity` (NED about the home), `quaternion` (body → NED) and `airspeed`. ArduPilot makes
//!   its own GPS, barometer and magnetometer from these.
//! * A packet of the wrong size or magic, or of another `frame_rate` than the bridge's
//!   (`--frame-rate`, ArduPilot's SIM_RATE_HZ), is dropped and counted;
//!   the plant is not stepped for it.
//! * ArduPilot gone (no packet for the idle timeout): the bridge stops stepping; the plant keeps
//!   its state.

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use aeroplant_proto::client::Transport;
use aeroplant_sitl::ardupilot::{FrameEvent, FrameTracker, JsonImu, JsonState, ServoPacket};
use anyhow::{Context, Result};

use super::{SurfaceMap, Vehicle};

/// What `aeroplant ardupilot` runs with.
#[derive(Debug, Clone)]
pub struct ArduPilotSettings {
    pub host: String,
    pub port: u16,
    pub idle_timeout: Duration,
    /// The physics rate every packet must ask for (a whole number of plant steps), Hz.
    pub frame_rate_hz: u16,
    /// Stop after this much simulated time (None: until ArduPilot goes or SIGINT).
    pub duration_s: Option<f64>,
}

/// How a run ended and what it counted.
#[derive(Debug, Clone, Default)]
pub struct ArduPilotReport {
    pub steps: u64,
    pub sim_s: f64,
    pub wall_s: f64,
    pub end: String,
    pub packets: u64,
    /// Packets of the wrong size or magic.
    pub rejected_packets: u64,
    /// Packets asking for another frame rate than the bridge's.
    pub rejected_rate: u64,
    /// Repeated frame counts (answered again, not stepped).
    pub repeats: u64,
    /// Frame counts skipped by ArduPilot (stepped once each time).
    pub skipped_frames: u64,
    /// ArduPilot restarts (frame count back): the plant was reset.
    pub restarts: u64,
    /// Packets with PWM values the map refused (the step used the last good deflections).
    pub rejected_pwm: u64,
}

fn reply<T: Transport>(v: &Vehicle<T>, out: &mut Vec<u8>) -> Result<()> {
    let t = v.truth();
    let s = JsonState {
        timestamp: t.t_s,
        imu: JsonImu { gyro: t.imu_rates_frd_rad_s, accel_body: t.imu_specific_force_frd_m_s2 },
        position: t.kin.pos_ned_m,
        quaternion: t.kin.quat_ned_frd,
        velocity: t.kin.vel_ned_m_s,
        airspeed: Some(t.airspeed_m_s),
        velocity_wind: None,
        rng_1: None,
        no_time_sync: None,
        no_lockstep: None,
    };
    out.clear();
    s.write_frame(out).map_err(|e| anyhow::anyhow!("{e}"))
}

/// Serves ArduPilot (module doc) until it goes, `stop` or the duration; `ready` gets the bound
/// address.
pub fn run<T: Transport>(
    v: &mut Vehicle<T>,
    map: &mut SurfaceMap,
    s: &ArduPilotSettings,
    stop: &AtomicBool,
    ready: impl FnOnce(SocketAddr),
) -> Result<ArduPilotReport> {
    let sock = UdpSocket::bind((s.host.as_str(), s.port)).with_context(|| format!("binding {}:{}", s.host, s.port))?;
    sock.set_read_timeout(Some(Duration::from_millis(50)))?;
    ready(sock.local_addr()?);
    let mut rep = ArduPilotReport::default();
    let mut tracker = FrameTracker::new();
    let mut about_trim = vec![0.0; v.info().surfaces.len()];
    let mut buf = [0u8; 512];
    let mut out = Vec::with_capacity(1024);
    let mut last_rx = Instant::now();
    let mut t_wall: Option<Instant> = None;
    rep.end = loop {
        if stop.load(Ordering::Relaxed) {
            break "stopped (signal)".to_string();
        }
        if let Some(d) = s.duration_s {
            if v.truth().t_s >= d - 1e-9 {
                break format!("duration {d} s reached");
            }
        }
        let (n, from) = match sock.recv_from(&mut buf) {
            Ok(x) => x,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                let waited = last_rx.elapsed();
                if waited > s.idle_timeout {
                    break format!("no packet from ArduPilot for {:.1} s", s.idle_timeout.as_secs_f64());
                }
                continue;
            }
            Err(e) => return Err(e).context("receiving from ArduPilot"),
        };
        last_rx = Instant::now();
        t_wall.get_or_insert_with(Instant::now);
        rep.packets += 1;
        let p = match ServoPacket::parse(&buf[..n]) {
            Ok(p) => p,
            Err(_) => {
                rep.rejected_packets += 1;
                continue;
            }
        };
        if p.frame_rate_hz != s.frame_rate_hz {
            rep.rejected_rate += 1;
            continue;
        }
        let ev = tracker.observe(p.frame_count);
        match ev {
            FrameEvent::First => {}
            FrameEvent::Repeat => rep.repeats += 1,
            FrameEvent::Reset { .. } => {
                rep.restarts += 1;
                v.reset()?;
            }
            FrameEvent::Next | FrameEvent::Skipped { .. } => {
                if let FrameEvent::Skipped { missed } = ev {
                    rep.skipped_frames += u64::from(missed);
                }
                if map.pwm(p.pwm(), &mut about_trim).is_err() {
                    rep.rejected_pwm += 1;
                }
                v.step(&about_trim)?;
            }
        }
        if !matches!(ev, FrameEvent::Repeat) || out.is_empty() {
            reply(v, &mut out)?;
        }
        sock.send_to(&out, from).context("answering ArduPilot")?;
    };
    rep.steps = v.steps;
    rep.sim_s = v.truth().t_s;
    rep.wall_s = t_wall.map_or(0.0, |t| t.elapsed().as_secs_f64());
    Ok(rep)
}
