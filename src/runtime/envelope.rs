//! The runtime's side of a moving flight condition: when the [`EnvelopeDriver`] says a model
//! update is due, lockstep, batch and offline runs build it at that step (sim time decides, so
//! runs are bit-identical), free-running hands it to a worker thread and takes the new model
//! over at the first step boundary after it is ready (the real-time thread never assembles or
//! discretises, and frees the old model's memory on the worker too).
//!
//! Between updates the totals' trim (V0, α0, θ0) follows the condition step by step
//! ([`crate::plant::DiscretePlant::set_total_trim`]), so the published totals are continuous.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError};

use super::fixed::FixedStr;
use crate::disturbance::TurbulenceTuner;
use crate::envelope::driver::Builder;
use crate::envelope::{Condition, EnvelopeDriver, Update};
use crate::plant::{DiscretePlant, GustInput};
use aeroplant_proto::MAX_SURFACES;

/// What the status reports about the flight condition (fixed size, no allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightStatusRt {
    /// The condition now (between updates it runs ahead of the model).
    pub v_m_s: f64,
    pub rho_kg_m3: f64,
    /// NaN when the condition is given by density.
    pub altitude_m: f64,
    pub mach: f64,
    pub q_pa: f64,
    pub alpha0_rad: f64,
    pub theta0_rad: f64,
    /// The model's condition.
    pub model_v_m_s: f64,
    pub model_rho_kg_m3: f64,
    pub trim_deflections_rad: [f64; MAX_SURFACES],
    pub n_surfaces: usize,
    pub mach_tables: FixedStr<96>,
    /// Least-damped elastic root of the model: mode, Re λ, Im λ (NaN when none).
    pub least_damped_mode: FixedStr<48>,
    pub least_damped_re: f64,
    pub least_damped_im: f64,
    pub model_updates: u64,
    pub moving: bool,
    /// Why the last move was stopped (empty when it was not).
    pub held: FixedStr<160>,
    /// Wall time of the last model update (assemble + discretise), ns.
    pub last_update_ns: u64,
}

impl Default for FlightStatusRt {
    fn default() -> Self {
        FlightStatusRt {
            v_m_s: f64::NAN,
            rho_kg_m3: f64::NAN,
            altitude_m: f64::NAN,
            mach: f64::NAN,
            q_pa: f64::NAN,
            alpha0_rad: f64::NAN,
            theta0_rad: f64::NAN,
            model_v_m_s: f64::NAN,
            model_rho_kg_m3: f64::NAN,
            trim_deflections_rad: [0.0; MAX_SURFACES],
            n_surfaces: 0,
            mach_tables: FixedStr::new(),
            least_damped_mode: FixedStr::new(),
            least_damped_re: f64::NAN,
            least_damped_im: f64::NAN,
            model_updates: 0,
            moving: false,
            held: FixedStr::new(),
            last_update_ns: 0,
        }
    }
}

/// A build request: the condition, the model's condition it takes over from, the turbulence.
type Request = (Condition, Condition, Option<TurbulenceTuner>);

struct Worker {
    requests: SyncSender<Request>,
    done: Receiver<(Result<Update, String>, u64)>,
    graveyard: SyncSender<DiscretePlant>,
}

fn spawn_worker(builder: Builder) -> std::io::Result<Worker> {
    let (requests, req_rx) = sync_channel::<Request>(1);
    let (done_tx, done) = sync_channel::<(Result<Update, String>, u64)>(1);
    let (graveyard, grave_rx) = sync_channel::<DiscretePlant>(4);
    std::thread::Builder::new().name("aeroplant-envelope".into()).spawn(move || {
        while let Ok((c, from, turbulence)) = req_rx.recv() {
            while grave_rx.try_recv().is_ok() {}
            let t0 = std::time::Instant::now();
            let r = builder.build(&c, &from, turbulence.as_ref());
            let ns = t0.elapsed().as_nanos() as u64;
            if done_tx.send((r, ns)).is_err() {
                break;
            }
        }
        while grave_rx.try_recv().is_ok() {}
    })?;
    Ok(Worker { requests, done, graveyard })
}

/// The moving flight condition of a plant whose artifact has a model family, flying
/// `schedule` if given; `threaded` for free-running. None without a family (the plant then
/// runs at its one condition; a schedule is then an error of the caller's).
pub fn for_family(
    family: Option<&crate::envelope::ModelFamily>,
    model: &crate::statespace::ContinuousModel,
    plant: &DiscretePlant,
    schedule: Option<&crate::envelope::Schedule>,
    threaded: bool,
) -> Result<Option<EnvelopeRt>, String> {
    let Some(family) = family else { return Ok(None) };
    let start = crate::envelope::driver::start_condition(model);
    let mut driver =
        EnvelopeDriver::new(std::sync::Arc::new(family.clone()), plant, start).map_err(|e| e.to_string())?;
    if let Some(s) = schedule {
        driver.set_schedule(s.clone());
    }
    EnvelopeRt::new(driver, plant, threaded).map(Some).map_err(|e| format!("starting the model builder thread: {e}"))
}

/// A driver and, in free-running, its worker.
pub struct EnvelopeRt {
    pub driver: EnvelopeDriver,
    worker: Option<Worker>,
    status: FlightStatusRt,
    scratch: [f64; MAX_SURFACES],
    last_update_ns: u64,
    /// The plant at the start condition, put back by [`EnvelopeRt::reset`].
    start_plant: DiscretePlant,
    /// Builds asked for before a reset whose results are still to come (free-running): dropped.
    stale_builds: u32,
}

impl EnvelopeRt {
    /// `threaded`: build on a worker thread (free-running). `plant` is the plant at the
    /// driver's start condition.
    pub fn new(driver: EnvelopeDriver, plant: &DiscretePlant, threaded: bool) -> std::io::Result<Self> {
        let worker = if threaded { Some(spawn_worker(driver.builder.clone())?) } else { None };
        let mut rt = EnvelopeRt {
            driver,
            worker,
            status: FlightStatusRt::default(),
            scratch: [0.0; MAX_SURFACES],
            last_update_ns: 0,
            start_plant: plant.clone(),
            stale_builds: 0,
        };
        rt.refresh_status();
        Ok(rt)
    }

    /// Before the step from sim time `t_s`: move the condition, update the model (and the
    /// turbulence filters of `gust`) when due (see the module doc), set the totals' trim and the
    /// gusts' airspeed. `timer` measures an inline build (ns).
    pub fn before_step(
        &mut self,
        t_s: f64,
        dt_s: f64,
        plant: &mut DiscretePlant,
        mut gust: Option<&mut GustInput>,
        timer: &dyn Fn() -> u64,
    ) {
        let tuner = gust.as_deref().and_then(GustInput::turbulence_tuner);
        match &self.worker {
            None => {
                let t0 = timer();
                if let Some(u) = self.driver.step_boundary(t_s, dt_s, plant, tuner.as_ref()) {
                    if let (Some(g), Some(f)) = (gust.as_deref_mut(), &u.turbulence) {
                        g.adopt_turbulence(f);
                    }
                    drop(u);
                    self.last_update_ns = timer().saturating_sub(t0);
                    self.refresh_status();
                } else if self.driver.refused.is_some() && self.status.held.is_empty() {
                    self.refresh_status();
                }
            }
            Some(w) => {
                let mut refresh = false;
                match w.done.try_recv() {
                    Ok((r, _)) if self.stale_builds > 0 => {
                        self.stale_builds -= 1;
                        if let Ok(u) = r {
                            let _ = w.graveyard.try_send(u.plant);
                        }
                    }
                    Ok((Ok(mut u), ns)) => {
                        match plant.adopt(&mut u.plant) {
                            Ok(()) => {
                                if let Some((idx, m)) = &u.rigid_change {
                                    plant.transform_states(idx, m);
                                }
                                if let (Some(g), Some(f)) = (gust.as_deref_mut(), &u.turbulence) {
                                    g.adopt_turbulence(f);
                                }
                                self.driver.taken_over(&mut u);
                                self.last_update_ns = ns;
                            }
                            Err(e) => self.driver.failed(e.to_string()),
                        }
                        let _ = w.graveyard.try_send(u.plant);
                        refresh = true;
                    }
                    Ok((Err(e), _)) => {
                        self.driver.failed(e);
                        refresh = true;
                    }
                    Err(TryRecvError::Empty) | Err(TryRecvError::Disconnected) => {}
                }
                if let Some(c) = self.driver.advance(t_s, dt_s) {
                    if w.requests.try_send((c, self.driver.request(), tuner)).is_err() {
                        self.driver.failed("the model builder is not running".into());
                        refresh = true;
                    }
                }
                if refresh {
                    self.refresh_status();
                }
            }
        }
        // The totals' trim follows the condition now.
        let now = self.driver.now();
        if let Ok(c) = now.resolve(&self.driver.builder.family.case.flight) {
            let nc = plant.n_inputs().min(MAX_SURFACES);
            let (a0, t0) = self.driver.builder.family.trim.attitude_into(c.q_pa, &mut self.scratch[..nc]);
            plant.set_total_trim(c.v_m_s, a0, t0);
            if let Some(g) = gust {
                g.set_airspeed(t_s, c.v_m_s);
            }
            let s = &mut self.status;
            s.v_m_s = c.v_m_s;
            s.rho_kg_m3 = c.rho_kg_m3;
            s.altitude_m = c.altitude_m.unwrap_or(f64::NAN);
            s.mach = c.mach;
            s.q_pa = c.q_pa;
            s.alpha0_rad = a0;
            s.theta0_rad = t0;
            s.moving = self.driver.is_moving();
        }
    }

    /// Reset to trim: the start condition's plant back in place of `plant` (its state is then
    /// reset by the caller), the driver at the start (a schedule flies again from t = 0). A build
    /// still running on the worker is dropped when it arrives. Allocates (a copy of the start
    /// plant).
    pub fn reset(&mut self, plant: &mut DiscretePlant) {
        if self.driver.pending() {
            self.stale_builds += 1;
        }
        if self.driver.updates > 0 {
            *plant = self.start_plant.clone();
        }
        self.driver.reset();
        self.status = FlightStatusRt::default();
        self.refresh_status();
    }

    fn refresh_status(&mut self) {
        let d = &self.driver;
        let m = d.model_condition();
        let s = &mut self.status;
        s.model_v_m_s = m.v_m_s;
        s.model_rho_kg_m3 = m.rho_kg_m3;
        if s.v_m_s.is_nan() {
            s.v_m_s = m.v_m_s;
            s.rho_kg_m3 = m.rho_kg_m3;
            s.altitude_m = m.altitude_m.unwrap_or(f64::NAN);
            s.mach = m.mach;
            s.q_pa = m.q_pa;
            s.alpha0_rad = d.trim.alpha0_rad;
            s.theta0_rad = d.trim.theta0_rad;
        }
        s.n_surfaces = d.trim.delta_rad.len().min(MAX_SURFACES);
        for (o, (b, t)) in s.trim_deflections_rad.iter_mut().zip(d.builder.base_actuators.iter().zip(&d.trim.delta_rad))
        {
            *o = b.trim + t;
        }
        s.mach_tables = FixedStr::from_str(&d.mach_tables);
        match &d.least_damped_elastic {
            Some((m, re, im)) => {
                s.least_damped_mode = FixedStr::from_str(m);
                s.least_damped_re = *re;
                s.least_damped_im = *im;
            }
            None => {
                s.least_damped_mode = FixedStr::new();
                s.least_damped_re = f64::NAN;
                s.least_damped_im = f64::NAN;
            }
        }
        s.model_updates = d.updates;
        s.held = FixedStr::from_str(d.refused.as_deref().unwrap_or(""));
        s.last_update_ns = self.last_update_ns;
    }

    pub fn status(&self) -> FlightStatusRt {
        self.status
    }

    /// Warnings not printed yet (each once); allocates only when there is one.
    pub fn take_warnings(&mut self) -> Vec<String> {
        self.driver.take_new_warnings()
    }
}

/// The protocol's view of a flight status.
pub fn flight_status(s: &FlightStatusRt) -> aeroplant_proto::FlightStatus {
    let least = (!s.least_damped_mode.is_empty()).then(|| {
        let wn = s.least_damped_re.hypot(s.least_damped_im);
        aeroplant_proto::LeastDampedRoot {
            mode: s.least_damped_mode.as_str().to_string(),
            re: s.least_damped_re,
            im: s.least_damped_im,
            damping_ratio: if wn > 0.0 { -s.least_damped_re / wn } else { f64::NAN },
            frequency_hz: s.least_damped_im / (2.0 * std::f64::consts::PI),
        }
    });
    aeroplant_proto::FlightStatus {
        v_m_s: s.v_m_s,
        altitude_m: (!s.altitude_m.is_nan()).then_some(s.altitude_m),
        rho_kg_m3: s.rho_kg_m3,
        mach: s.mach,
        q_pa: s.q_pa,
        alpha0_rad: s.alpha0_rad,
        theta0_rad: s.theta0_rad,
        trim_deflections_rad: s.trim_deflections_rad[..s.n_surfaces].to_vec(),
        model_v_m_s: s.model_v_m_s,
        model_rho_kg_m3: s.model_rho_kg_m3,
        mach_tables: s.mach_tables.as_str().to_string(),
        least_damped_elastic: least,
        model_updates: s.model_updates,
        moving: s.moving,
        held: (!s.held.is_empty()).then(|| s.held.as_str().to_string()),
        last_update_s: s.last_update_ns as f64 * 1e-9,
    }
}
