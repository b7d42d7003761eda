//! Autopilots in the loop: `aeroplant px4` ([`px4`], PX4's `simulator_mavlink` interface) and
//! `aeroplant ardupilot` ([`ardupilot`], ArduPilot's SITL JSON backend). Each is a separate
//! process, a lockstep client of a running plant (zenoh or iceoryx2), that is the autopilot's
//! simulator: it turns the plant's outputs into what the autopilot reads and the autopilot's
//! outputs into surface commands. This file owns the part both share, the [`Vehicle`]: the
//! plant client, the kinematics and the truth the sensors are made from. The wire formats,
//! sensor models, kinematics integrator and surface mapping are the `aeroplant-sitl` crate's.
//!
//! # One autopilot step
//! The autopilot runs at its own step (PX4: 4 ms by default; ArduPilot: 1/`frame_rate` of its
//! servo packets); the plant runs its own dt underneath, which must divide the autopilot step.
//! [`Vehicle::step`] sends the mapped deflections for each of the plant steps of one autopilot
//! step (lockstep, [`PlantClient::step`]) and integrates the kinematics after each.
//!
//! # Kinematics: the linear plant about trim, the nonlinear kinematics about the earth
//! The dynamics are the plant's linear model about its trim (V0, α0, θ0, wings level). What an
//! autopilot also needs, position, velocity over ground and attitude, comes from the full
//! nonlinear kinematic equations driven by the plant's motion:
//! * body velocity (FRD) from the published totals V = V0 + u, α = α0 + Δα and the sideslip
//!   β: (V cos α cos β, V sin β, V sin α cos β);
//! * body rates (FRD) from the stability-axis perturbations p, q, r rotated by α0 (the trim
//!   rates are zero): p_b = p cos α0 − r sin α0, q_b = q, r_b = p sin α0 + r cos α0;
//! * the attitude quaternion and the NED position integrated from them
//!   ([`aeroplant_sitl::kinematics::Kinematics`]: exact for rates and velocity held over each
//!   plant step), from the trim attitude (φ = 0, θ = θ0, ψ = 0) at the home point.
//!
//! So GPS, barometer and magnetometer follow the same motion as the IMU. The plant's own θ and
//! φ outputs are the linearised integrals of the same rates; the two agree to second order in
//! the perturbation. The linear model is valid near trim: the vehicle warns once when the
//! perturbations leave [`crate::defaults::SITL_VALID_ALPHA_RAD`] (Δα),
//! [`crate::defaults::SITL_VALID_BETA_RAD`] (β), [`crate::defaults::SITL_VALID_PHI_RAD`] (φ)
//! or [`crate::defaults::SITL_VALID_DV_REL`] (ΔV/V0).
//!
//! # Sensors
//! The IMU is the plant's sensor named `imu` when the model has one (outputs `imu_fx..imu_r`:
//! the specific-force and rate perturbations at the IMU, body axes, elastic terms included),
//! read as the trim reading g (sin θ0, 0, −cos θ0) plus the perturbation. A model without it
//! gives the rigid-body rates and, for the accelerometer, gravity in the current attitude
//! (no manoeuvre accelerations): stated on the ready line. Barometer and pitot from ISA at the
//! altitude (the start condition's altitude minus the NED down position), the magnetometer
//! from a stated field, GPS from the geodetic position about the home.
//!
//! # Surface and throttle commands
//! Autopilot outputs map to deflections **about the plant's trim** (`Info.flight`'s trim
//! deflections): a neutral output (PX4 0, ArduPilot's PWM trim) holds the trim. The throttle
//! is absolute (PX4's motor 0…1, ArduPilot's throttle PWM from min to max) and drives the
//! plant's engine channel when the model has one (a case with `[thrust]`). The tables are in
//! `config/sitl/`.

pub mod ardupilot;
pub mod args;
pub mod px4;

use std::time::Duration;

use aeroplant_proto::client::{PlantClient, Transport};
use aeroplant_proto::{Info, Mode, State};
use aeroplant_sitl::kinematics::{Euler, Home, Kinematics, KinematicsOutput};
use aeroplant_sitl::mapping::{MapError, Mapping, MappingTable, PX4_CHANNELS};
use aeroplant_sitl::sensors::{gravity_specific_force_frd, plant_specific_force_frd, SensorTruth};
use anyhow::{anyhow, bail, Result};

use crate::defaults;
use crate::disturbance::isa;

/// Autopilot outputs → deflections about trim, in the plant's surface order: a table of
/// [`aeroplant_sitl::mapping`] (`config/sitl/`) whose surfaces are the plant's (a plant surface
/// the table leaves out stays at trim). The table's throttle, absolute (0…1), becomes the
/// plant's throttle channel about its trim throttle; without one in the table (or while the
/// autopilot's throttle output is not configured) the plant's engine holds its trim throttle.
pub struct SurfaceMap {
    mapping: Mapping,
    /// Plant index of each of the table's surfaces.
    to_plant: Vec<usize>,
    /// The plant's throttle channel and its trim throttle (the vehicle's [`TrimPoint`]).
    throttle: Option<(usize, f64)>,
    scratch: Vec<f64>,
}

impl SurfaceMap {
    /// Reads the table `path` and checks it against the plant's surfaces; `trim` is the
    /// vehicle's (its deflections in `info.surfaces` order).
    pub fn load(path: &std::path::Path, info: &Info, trim: &TrimPoint) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let table: MappingTable = toml::from_str(&text).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let names: Vec<&str> = info.surfaces.iter().map(|s| s.name.as_str()).collect();
        let mapping = Mapping::new(table, Some(&names)).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let to_plant: Vec<usize> =
            mapping.surface_names().map(|n| names.iter().position(|p| *p == n).unwrap_or(usize::MAX)).collect();
        if to_plant.contains(&usize::MAX) {
            bail!("{}: a surface is not one of the plant's ({})", path.display(), names.join(", "));
        }
        let plant_throttle = names.iter().position(|n| *n == aeroplant_proto::outputs::THROTTLE_CHANNEL);
        let throttle = match (mapping.table().throttle, plant_throttle) {
            (Some(t), None) => bail!(
                "{}: [throttle] channel {}: the plant has no engine (a case with [thrust] gives one)",
                path.display(),
                t.channel
            ),
            (Some(_), Some(i)) => {
                let t0 = trim.deflections_rad.get(i).copied().ok_or_else(|| {
                    anyhow!("the plant's trim has no throttle entry (its model artifact is older: assemble it again)")
                })?;
                Some((i, t0))
            }
            (None, _) => None,
        };
        Ok(SurfaceMap { scratch: vec![0.0; to_plant.len()], mapping, to_plant, throttle })
    }

    /// Whether the table flies the plant's throttle.
    pub fn flies_throttle(&self) -> bool {
        self.throttle.is_some()
    }

    fn scatter(&self, throttle: Option<f64>, out: &mut [f64]) {
        out.fill(0.0);
        for (&i, &d) in self.to_plant.iter().zip(&self.scratch) {
            out[i] = d;
        }
        if let (Some((i, trim)), Some(t)) = (self.throttle, throttle) {
            out[i] = t - trim;
        }
    }

    /// PX4's actuator outputs (servos −1…1, motor 0…1) → `out` (plant order, about trim). An
    /// error (a non-finite control) leaves `out` as it was.
    pub fn px4(&mut self, controls: &[f32; PX4_CHANNELS], out: &mut [f64]) -> Result<(), MapError> {
        self.mapping.map_px4(controls, &mut self.scratch)?;
        let throttle = self.mapping.throttle_px4(controls)?;
        self.scatter(throttle, out);
        Ok(())
    }

    /// ArduPilot's PWM outputs (µs) → `out` (plant order, about trim).
    pub fn pwm(&mut self, pwm_us: &[u16], out: &mut [f64]) -> Result<(), MapError> {
        self.mapping.map_pwm(pwm_us, &mut self.scratch)?;
        let throttle = self.mapping.throttle_pwm(pwm_us)?;
        self.scatter(throttle, out);
        Ok(())
    }
}

/// Standard gravity, m/s² (the plant's models use it; Info does not carry g).
const G_M_S2: f64 = 9.80665;

/// Indices of the outputs the vehicle reads.
#[derive(Debug, Clone, Copy)]
struct Columns {
    total_v: usize,
    total_alpha: usize,
    beta: usize,
    p: usize,
    q: usize,
    r: usize,
    phi: usize,
    theta: usize,
    /// `imu_fx, imu_fy, imu_fz, imu_p, imu_q, imu_r`.
    imu: Option<[usize; 6]>,
}

impl Columns {
    fn of(info: &Info) -> Result<Self> {
        let find = |n: &str| {
            info.outputs.iter().position(|o| o.name == n).ok_or_else(|| {
                anyhow!("the plant publishes no output '{n}' (an autopilot needs the totals and the rigid-body states)")
            })
        };
        let imu = ["imu_fx", "imu_fy", "imu_fz", "imu_p", "imu_q", "imu_r"]
            .map(|n| info.outputs.iter().position(|o| o.name == n));
        let imu = if imu.iter().all(Option::is_some) { Some(imu.map(|i| i.unwrap_or(0))) } else { None };
        Ok(Columns {
            total_v: find("total_V_m_s")?,
            total_alpha: find("total_alpha_rad")?,
            beta: find("beta")?,
            p: find("p")?,
            q: find("q")?,
            r: find("r")?,
            phi: find("phi")?,
            theta: find("theta")?,
            imu,
        })
    }
}

/// The trim the plant flies about (from `Info.flight`).
#[derive(Debug, Clone)]
pub struct TrimPoint {
    pub v_m_s: f64,
    pub alpha0_rad: f64,
    pub theta0_rad: f64,
    /// ISA altitude of the start condition (its own, or that of its density), m.
    pub altitude_m: f64,
    /// Absolute trim deflections, `Info.surfaces` order, rad.
    pub deflections_rad: Vec<f64>,
}

/// What the sensors and the autopilot's ground truth are made from, after a step.
#[derive(Debug, Clone, Copy)]
pub struct Truth {
    /// Simulated time since the vehicle started (or was reset), s.
    pub t_s: f64,
    pub kin: KinematicsOutput,
    /// Body (FRD) rigid-body rates, rad/s.
    pub rates_frd_rad_s: [f64; 3],
    /// Body (FRD) velocity through the air, m/s.
    pub vel_frd_m_s: [f64; 3],
    /// What the IMU reads: specific force (m/s²) and rates (rad/s), FRD.
    pub imu_specific_force_frd_m_s2: [f64; 3],
    pub imu_rates_frd_rad_s: [f64; 3],
    pub airspeed_m_s: f64,
    /// ISA altitude, m.
    pub altitude_m: f64,
    pub static_pressure_pa: f64,
    pub temperature_k: f64,
    pub density_kg_m3: f64,
}

impl Truth {
    /// The sensor models' input.
    pub fn sensor_truth(&self) -> SensorTruth {
        SensorTruth {
            specific_force_frd_m_s2: self.imu_specific_force_frd_m_s2,
            rates_frd_rad_s: self.imu_rates_frd_rad_s,
            quat_ned_frd: self.kin.quat_ned_frd,
            static_pressure_pa: self.static_pressure_pa,
            temperature_k: self.temperature_k,
            pressure_altitude_m: self.altitude_m,
            airspeed_m_s: self.airspeed_m_s,
            density_kg_m3: self.density_kg_m3,
        }
    }
}

/// The plant as an autopilot's vehicle (module doc).
pub struct Vehicle<T: Transport> {
    client: PlantClient<T>,
    cols: Columns,
    pub trim: TrimPoint,
    pub home: Home,
    plant_dt_s: f64,
    plant_steps: u64,
    kin: Kinematics,
    state: State,
    cmd_rad: Vec<f64>,
    truth: Truth,
    /// Autopilot steps taken.
    pub steps: u64,
    warned_validity: bool,
    /// ISA lookups outside 0..20 000 m (the altitude is clamped for the barometer).
    pub altitude_clamped: u64,
}

impl<T: Transport> Vehicle<T> {
    /// Connects over `t` to a lockstep plant, resets it unless `keep_state`, and makes the
    /// vehicle for an autopilot step of `step_s`.
    pub fn connect(t: T, timeout: Duration, step_s: f64, home: Home, keep_state: bool) -> Result<Self> {
        let mut client = PlantClient::connect(t, timeout).map_err(|e| anyhow!("connecting to the plant: {e}"))?;
        let info = client.info().clone();
        if info.mode != Mode::Lockstep {
            bail!(
                "the plant runs {:?}; an autopilot bridge needs a lockstep plant (aeroplant run --mode lockstep)",
                info.mode
            );
        }
        let cols = Columns::of(&info)?;
        let f = info.flight.as_ref().ok_or_else(|| {
            anyhow!("the plant's Info has no flight condition (its model artifact is older: assemble it again)")
        })?;
        let altitude_m = match f.altitude_m {
            Some(h) => h,
            None => isa::isa_altitude_for_density_m(f.rho_kg_m3)
                .ok_or_else(|| anyhow!("the plant's density {} kg/m3 has no ISA altitude", f.rho_kg_m3))?,
        };
        let trim = TrimPoint {
            v_m_s: f.v_m_s,
            alpha0_rad: f.alpha0_rad,
            theta0_rad: f.theta0_rad,
            altitude_m,
            deflections_rad: f.trim_deflections_rad.clone(),
        };
        if trim.deflections_rad.len() != info.surfaces.len() {
            bail!(
                "the plant's Info has {} trim deflections for {} surfaces",
                trim.deflections_rad.len(),
                info.surfaces.len()
            );
        }
        let plant_dt_s = info.dt_ns as f64 * 1e-9;
        let ratio = step_s / plant_dt_s;
        let plant_steps = ratio.round();
        if !(plant_steps >= 1.0 && (ratio - plant_steps).abs() <= 1e-9 * ratio) {
            bail!(
                "the autopilot step {} s is not a whole number of plant steps ({} s, rate {} Hz)",
                step_s,
                plant_dt_s,
                1.0 / plant_dt_s
            );
        }
        let state = if keep_state { client.latest_state(timeout) } else { client.reset_and_wait() }
            .map_err(|e| anyhow!("the plant's first state: {e}"))?;
        let kin = Kinematics::new(Euler { roll_rad: 0.0, pitch_rad: trim.theta0_rad, yaw_rad: 0.0 }, [0.0; 3]);
        let cmd_rad = trim.deflections_rad.clone();
        let mut v = Vehicle {
            client,
            cols,
            trim,
            home,
            plant_dt_s,
            plant_steps: plant_steps as u64,
            kin,
            state,
            cmd_rad,
            truth: Truth {
                t_s: 0.0,
                kin: KinematicsOutput {
                    vel_ned_m_s: [0.0; 3],
                    euler: Euler { roll_rad: 0.0, pitch_rad: 0.0, yaw_rad: 0.0 },
                    quat_ned_frd: [1.0, 0.0, 0.0, 0.0],
                    pos_ned_m: [0.0; 3],
                },
                rates_frd_rad_s: [0.0; 3],
                vel_frd_m_s: [0.0; 3],
                imu_specific_force_frd_m_s2: [0.0; 3],
                imu_rates_frd_rad_s: [0.0; 3],
                airspeed_m_s: 0.0,
                altitude_m: 0.0,
                static_pressure_pa: 0.0,
                temperature_k: 0.0,
                density_kg_m3: 0.0,
            },
            steps: 0,
            warned_validity: false,
            altitude_clamped: 0,
        };
        v.truth = v.truth_now(0.0, v.kin_output());
        Ok(v)
    }

    /// Back to the start: the plant reset to trim, the kinematics at the home in the trim
    /// attitude, the step count and time at 0.
    pub fn reset(&mut self) -> Result<()> {
        self.state = self.client.reset_and_wait().map_err(|e| anyhow!("resetting the plant: {e}"))?;
        self.kin = Kinematics::new(Euler { roll_rad: 0.0, pitch_rad: self.trim.theta0_rad, yaw_rad: 0.0 }, [0.0; 3]);
        self.steps = 0;
        self.warned_validity = false;
        self.truth = self.truth_now(0.0, self.kin_output());
        Ok(())
    }

    pub fn info(&self) -> &Info {
        self.client.info()
    }

    /// Whether the model has the `imu` sensor the IMU is read from.
    pub fn has_imu(&self) -> bool {
        self.cols.imu.is_some()
    }

    /// The truth after the last step (or at the start).
    pub fn truth(&self) -> &Truth {
        &self.truth
    }

    /// Plant steps per autopilot step.
    pub fn plant_steps(&self) -> u64 {
        self.plant_steps
    }

    fn kin_output(&self) -> KinematicsOutput {
        let vel = self.vel_frd();
        KinematicsOutput {
            vel_ned_m_s: self.kin.vel_ned_m_s(vel),
            euler: self.kin.euler(),
            quat_ned_frd: self.kin.quat_ned_frd,
            pos_ned_m: self.kin.pos_ned_m,
        }
    }

    fn value(&self, i: usize) -> f64 {
        self.state.values.get(i).copied().unwrap_or(0.0)
    }

    fn vel_frd(&self) -> [f64; 3] {
        let (v, a, b) = (self.value(self.cols.total_v), self.value(self.cols.total_alpha), self.value(self.cols.beta));
        [v * a.cos() * b.cos(), v * b.sin(), v * a.sin() * b.cos()]
    }

    fn rates_frd(&self) -> [f64; 3] {
        let (p, q, r) = (self.value(self.cols.p), self.value(self.cols.q), self.value(self.cols.r));
        let (s, c) = self.trim.alpha0_rad.sin_cos();
        [p * c - r * s, q, p * s + r * c]
    }

    fn truth_now(&mut self, t_s: f64, kin: KinematicsOutput) -> Truth {
        let rates = self.rates_frd();
        let vel = self.vel_frd();
        let (f, w) = match self.cols.imu {
            Some(i) => (
                plant_specific_force_frd(
                    [self.value(i[0]), self.value(i[1]), self.value(i[2])],
                    self.trim.theta0_rad,
                    G_M_S2,
                ),
                [self.value(i[3]), self.value(i[4]), self.value(i[5])],
            ),
            None => (gravity_specific_force_frd(kin.quat_ned_frd, G_M_S2), rates),
        };
        let altitude_m = self.trim.altitude_m - kin.pos_ned_m[2];
        let h = altitude_m.clamp(0.0, isa::ISA_MAX_ALTITUDE_M);
        if h != altitude_m {
            self.altitude_clamped += 1;
        }
        let air = |r: Result<f64, crate::disturbance::DisturbanceError>| r.unwrap_or(f64::NAN);
        Truth {
            t_s,
            kin,
            rates_frd_rad_s: rates,
            vel_frd_m_s: vel,
            imu_specific_force_frd_m_s2: f,
            imu_rates_frd_rad_s: w,
            airspeed_m_s: self.value(self.cols.total_v),
            altitude_m,
            static_pressure_pa: air(isa::isa_pressure_pa(h)),
            temperature_k: air(isa::isa_temperature_k(h)),
            density_kg_m3: air(isa::isa_density_kg_m3(h)),
        }
    }

    /// One autopilot step with the deflections `about_trim_rad` (added to the trim, in the
    /// plant's surface order): the plant steps, the kinematics follow. Returns the new truth.
    pub fn step(&mut self, about_trim_rad: &[f64]) -> Result<&Truth> {
        for (c, (t, d)) in self.cmd_rad.iter_mut().zip(self.trim.deflections_rad.iter().zip(about_trim_rad)) {
            *c = t + d;
        }
        let mut kin = self.kin_output();
        for _ in 0..self.plant_steps {
            let vel = self.vel_frd();
            let rates = self.rates_frd();
            self.state = self.client.step(&self.cmd_rad).map_err(|e| anyhow!("plant step: {e}"))?;
            // The rates and velocity of the step held over it (the plant's zero-order hold).
            kin = self.kin.step(vel, rates, self.plant_dt_s);
        }
        self.steps += 1;
        let t_s = self.steps as f64 * self.plant_steps as f64 * self.plant_dt_s;
        self.truth = self.truth_now(t_s, kin);
        self.check_validity();
        Ok(&self.truth)
    }

    fn check_validity(&mut self) {
        if self.warned_validity {
            return;
        }
        let da = self.value(self.cols.total_alpha) - self.trim.alpha0_rad;
        let beta = self.value(self.cols.beta);
        let phi = self.value(self.cols.phi);
        let dv = (self.value(self.cols.total_v) - self.trim.v_m_s) / self.trim.v_m_s;
        let out = [
            ("Δα", da, defaults::SITL_VALID_ALPHA_RAD, "rad"),
            ("β", beta, defaults::SITL_VALID_BETA_RAD, "rad"),
            ("φ", phi, defaults::SITL_VALID_PHI_RAD, "rad"),
            ("ΔV/V0", dv, defaults::SITL_VALID_DV_REL, ""),
        ]
        .into_iter()
        .find(|(_, x, lim, _)| x.abs() > *lim);
        if let Some((name, x, lim, unit)) = out {
            self.warned_validity = true;
            eprintln!(
                "aeroplant: warning: {name} = {x:.4} {unit} at t = {:.3} s is beyond {lim} {unit}: the linear model about trim is leaving its range of validity (warned once)",
                self.truth.t_s
            );
        }
    }

    /// The plant's latest state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The plant's θ output (perturbation), for the consistency checks of the tests.
    pub fn theta_perturbation(&self) -> f64 {
        self.value(self.cols.theta)
    }
}
