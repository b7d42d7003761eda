//! The aeroplant plant as an FMI 2.0 Co-Simulation FMU: the C ABI (`fmi2*` functions) around
//! [`aeroplant::plant::DiscretePlant`]. `aeroplant fmu` packages this library as
//! `binaries/linux64/aeroplant.so` with `modelDescription.xml` and the model in `resources/`;
//! the variable table both sides use is [`aeroplant::fmu`].
//!
//! * An instance is a `Box<Instance>` behind the `fmi2Component` pointer; there is no global
//!   state, so any number of instances run side by side in one process.
//! * Every entry point runs inside [`std::panic::catch_unwind`]; a panic becomes `fmi2Error`
//!   (logged) and never unwinds into the importer.
//! * Messages go to the importer's `logger` callback (C-variadic) as `"%s"` plus one C string.
//!   Errors and warnings are always logged; information only with `loggingOn`.
//! * `fmi2DoStep` advances `h / dt` plant steps with the surface commands held; a step that is
//!   not a whole multiple of `dt_s` (relative tolerance [`STEP_RELATIVE_TOLERANCE`]), or that
//!   does not start at the FMU's current time, is refused with `fmi2Error` and a log message and
//!   changes nothing. No allocation per step: the buffers are sized at instantiation.
//! * Gust inputs (a model with gust axes): at `fmi2ExitInitializationMode` the gust angles start
//!   at velocity / airspeed; at the start of `fmi2DoStep` the angle of each gust input set since
//!   the last step moves to velocity / airspeed ([`DiscretePlant::jump_gust_angles`]: a jump is a
//!   step of the angle, its rate's impulse included; an input not set leaves its angle where the
//!   plant holds it); over the step the angles' rates are the first derivatives set by
//!   `fmi2SetRealInputDerivatives` for that step (divided by the airspeed), else 0. A derivative
//!   is used by the next `fmi2DoStep` only. Derivatives of surface commands are
//!   accepted and ignored (the commands are held, as by the daemon and `aeroplant simulate`).
//! * The `fixed` parameters (step, actuator dynamics and limits) are applied at
//!   `fmi2ExitInitializationMode`, by rebuilding the plant when one of them changed.
//!
//! # Safety
//!
//! The `fmi2*` functions are the FMI 2.0 C interface: the importer passes the pointers the
//! standard describes (a component from `fmi2Instantiate`, arrays of the given lengths, valid C
//! strings). Null components and null arrays with a nonzero length are refused.

#![allow(clippy::missing_safety_doc)] // one contract for every entry point: see the crate docs.

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use aeroplant::artifact::ModelArtifact;
use aeroplant::fmu::{
    feedthrough, gust_feedthrough, gust_state_index, variables, FmuSetup, GustFeedthrough, VarKind, Variable,
    MODEL_FILE, SETUP_FILE, STEP_RELATIVE_TOLERANCE,
};
use aeroplant::plant::{DiscretePlant, StepOutcome};
use aeroplant::statespace::ContinuousModel;

pub type Fmi2Component = *mut c_void;
pub type Fmi2Status = c_int;
pub type Fmi2Boolean = c_int;
pub type Fmi2ValueReference = u32;

pub const FMI2_OK: Fmi2Status = 0;
pub const FMI2_WARNING: Fmi2Status = 1;
pub const FMI2_DISCARD: Fmi2Status = 2;
pub const FMI2_ERROR: Fmi2Status = 3;
pub const FMI2_FATAL: Fmi2Status = 4;
/// `fmi2Type`: co-simulation.
pub const FMI2_COSIMULATION: c_int = 1;
/// `fmi2StatusKind` values.
pub const FMI2_DO_STEP_STATUS: c_int = 0;
pub const FMI2_PENDING_STATUS: c_int = 1;
pub const FMI2_LAST_SUCCESSFUL_TIME: c_int = 2;
pub const FMI2_TERMINATED: c_int = 3;

/// `fmi2CallbackLogger`: `(env, instanceName, status, category, message, ...)`.
pub type Fmi2Logger = unsafe extern "C" fn(*mut c_void, *const c_char, Fmi2Status, *const c_char, *const c_char, ...);

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct Fmi2CallbackFunctions {
    pub logger: Option<Fmi2Logger>,
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, Fmi2Status)>,
    pub component_environment: *mut c_void,
}

/// Where an instance is in the FMI 2.0 co-simulation state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Instantiated,
    Initialization,
    Step,
    Terminated,
    /// After a divergence or a failed rebuild: only reset, terminate, free (and reads).
    Error,
}

/// Logging channel: the importer's callback, its environment and the instance name.
struct Log {
    logger: Option<Fmi2Logger>,
    env: *mut c_void,
    name: CString,
    on: bool,
}

impl Log {
    fn emit(&self, status: Fmi2Status, category: &str, msg: &str) {
        let Some(f) = self.logger else { return };
        let cat = CString::new(category).unwrap_or_default();
        let m = CString::new(msg.replace('\0', " ")).unwrap_or_default();
        // SAFETY: the importer's logger with a "%s" format and one C string argument.
        unsafe { f(self.env, self.name.as_ptr(), status, cat.as_ptr(), c"%s".as_ptr(), m.as_ptr()) }
    }
    fn error(&self, msg: &str) {
        self.emit(FMI2_ERROR, "logStatusError", msg);
    }
    fn warning(&self, msg: &str) {
        self.emit(FMI2_WARNING, "logStatusWarning", msg);
    }
    fn info(&self, msg: &str) {
        if self.on {
            self.emit(FMI2_OK, "logAll", msg);
        }
    }
}

/// One FMU instance.
pub struct Instance {
    log: Log,
    mode: Mode,
    model: ContinuousModel,
    /// The setup of `resources/fmu.json` (what fmi2Reset returns to).
    default_setup: FmuSetup,
    /// The setup the plant was built with.
    built: FmuSetup,
    /// The parameters as set now (applied at exitInitializationMode).
    setup: FmuSetup,
    plant: DiscretePlant,
    vars: Vec<Variable>,
    /// Inputs as set (absolute deflections).
    u: Vec<f64>,
    /// The inputs the plant's outputs were computed with (the command of the last step).
    held: Vec<f64>,
    y: Vec<f64>,
    /// Nonzero D entries (output, input, value): outputs follow an input set between steps.
    feed: Vec<(usize, usize, f64)>,
    /// Gust velocities as set (m/s, one per gust axis).
    gust_v: Vec<f64>,
    /// Gust inputs set since the last doStep (or exitInitializationMode): the next doStep moves
    /// their angles to them; an input not set leaves its angle where the plant holds it.
    gust_set: Vec<bool>,
    /// First derivatives of the gust velocities for the next doStep (m/s², 0 when not set).
    gust_dv: Vec<f64>,
    /// Scratch: gust angles (rad) and their rates (rad/s) for the plant.
    gust_angle: Vec<f64>,
    gust_rate: Vec<f64>,
    /// How outputs follow a gust input set between steps (per rad of gust angle).
    gust_feed: GustFeedthrough,
    start_time: f64,
    steps: u64,
}

fn resource_dir(uri: &str) -> PathBuf {
    let path = if let Some(rest) = uri.strip_prefix("file://") {
        // file:///abs or file://localhost/abs
        rest.strip_prefix("localhost").unwrap_or(rest)
    } else if let Some(rest) = uri.strip_prefix("file:") {
        rest
    } else {
        uri
    };
    let bytes = path.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            if let (Some(h), Some(l)) = (hex(bytes[i + 1]), hex(bytes[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    use std::os::unix::ffi::OsStringExt;
    PathBuf::from(std::ffi::OsString::from_vec(out))
}

impl Instance {
    /// Reads `resources/`, checks the GUID, builds the plant.
    fn new(log: Log, guid: &str, resources: &str) -> Result<Box<Self>, (Log, String)> {
        let dir = resource_dir(resources);
        let setup_path = dir.join(SETUP_FILE);
        let setup = match std::fs::read_to_string(&setup_path) {
            Ok(t) => FmuSetup::from_json(&t).map_err(|e| format!("{}: {e}", setup_path.display())),
            Err(e) => Err(format!("{}: cannot read: {e}", setup_path.display())),
        };
        let setup = match setup {
            Ok(s) => s,
            Err(e) => return Err((log, e)),
        };
        if setup.guid() != guid {
            return Err((
                log,
                format!(
                    "GUID {guid} is not this FMU's ({}): modelDescription.xml and resources/ do not belong together",
                    setup.guid()
                ),
            ));
        }
        let art_path = dir.join(MODEL_FILE);
        let art = match ModelArtifact::read(&art_path) {
            Ok(a) => a,
            Err(e) => return Err((log, e.to_string())),
        };
        if art.model_hash() != setup.model_hash {
            return Err((
                log,
                format!(
                    "{}: model hash {} is not the FMU's {}",
                    art_path.display(),
                    art.model_hash(),
                    setup.model_hash
                ),
            ));
        }
        let plant = match setup.build_plant(&art.model) {
            Ok(p) => p,
            Err(e) => return Err((log, format!("{}: {e}", art_path.display()))),
        };
        let vars = variables(&plant, &setup);
        let trim = plant.trim_command().to_vec();
        let ng = plant.gusts().len();
        let inst = Box::new(Instance {
            gust_v: vec![0.0; ng],
            gust_dv: vec![0.0; ng],
            gust_set: vec![false; ng],
            gust_angle: vec![0.0; ng],
            gust_rate: vec![0.0; ng],
            gust_feed: gust_feedthrough(&plant),
            log,
            mode: Mode::Instantiated,
            model: art.model,
            default_setup: setup.clone(),
            built: setup.clone(),
            setup,
            feed: feedthrough(&plant),
            y: vec![0.0; plant.n_outputs()],
            u: trim.clone(),
            held: trim,
            vars,
            plant,
            start_time: 0.0,
            steps: 0,
        });
        inst.log.info(&format!(
            "plant built: {} states, {} inputs, {} outputs, dt {} s",
            inst.plant.n_states(),
            inst.plant.n_inputs(),
            inst.plant.n_outputs(),
            inst.plant.dt_s()
        ));
        Ok(inst)
    }

    fn time(&self) -> f64 {
        self.start_time + self.steps as f64 * self.plant.dt_s()
    }

    /// Rebuilds the plant if a parameter changed (allocates; not on the step path).
    fn rebuild(&mut self) -> Result<(), String> {
        if self.setup != self.built {
            let p = self.setup.build_plant(&self.model).map_err(|e| format!("parameters: {e}"))?;
            self.feed = feedthrough(&p);
            self.gust_feed = gust_feedthrough(&p);
            self.plant = p;
            self.built = self.setup.clone();
            self.log.info(&format!("plant rebuilt with the parameters set (dt {} s)", self.plant.dt_s()));
        }
        Ok(())
    }

    /// [`rebuild`](Self::rebuild), then checks the inputs against the (new) limits.
    fn apply_parameters(&mut self) -> Result<(), String> {
        self.rebuild()?;
        for (i, &v) in self.u.iter().enumerate() {
            let a = &self.setup.actuators[i];
            if !(v >= a.min_rad && v <= a.max_rad) {
                return Err(format!(
                    "{} = {v} rad is outside the position limits [{}, {}]",
                    aeroplant::fmu::input_name(&a.surface),
                    a.min_rad,
                    a.max_rad
                ));
            }
        }
        Ok(())
    }

    fn reset(&mut self) -> Result<(), String> {
        self.setup = self.default_setup.clone();
        self.apply_parameters()?;
        self.plant.reset_to_trim();
        self.u.copy_from_slice(self.plant.trim_command());
        self.held.copy_from_slice(self.plant.trim_command());
        self.gust_v.fill(0.0);
        self.gust_dv.fill(0.0);
        self.gust_set.fill(false);
        self.start_time = 0.0;
        self.steps = 0;
        self.mode = Mode::Instantiated;
        Ok(())
    }

    fn var(&self, vr: Fmi2ValueReference) -> Option<&Variable> {
        self.vars.get(vr as usize)
    }

    fn get_real(&mut self, vr: Fmi2ValueReference) -> Result<f64, String> {
        let kind = self.var(vr).ok_or_else(|| format!("fmi2GetReal: no variable with value reference {vr}"))?.kind;
        Ok(match kind {
            VarKind::Input(i) => self.u[i],
            VarKind::Output(i) => {
                // In initialization mode the outputs follow the parameters set so far (D scales
                // with a second-order actuator's ωn²): rebuild first if one changed.
                if self.mode == Mode::Initialization {
                    self.rebuild().map_err(|e| format!("fmi2GetReal: {e}"))?;
                }
                let mut y = self.plant.outputs()[i];
                for &(o, j, d) in &self.feed {
                    if o == i && self.u[j] != self.held[j] {
                        y += d * (self.u[j] - self.held[j]);
                    }
                }
                // A gust input set since the last step moves the angle: in step mode as the jump
                // the next doStep applies, before it as the initial angle.
                let gust: &[(usize, usize, f64)] = match self.mode {
                    Mode::Step => &self.gust_feed.step,
                    Mode::Instantiated | Mode::Initialization => &self.gust_feed.init,
                    Mode::Terminated | Mode::Error => &[],
                };
                let v_m_s = self.plant.combined().airspeed_m_s;
                for &(o, k, c) in gust {
                    if o != i || !self.gust_set[k] {
                        continue;
                    }
                    let dg = self.gust_v[k] / v_m_s - self.plant.state()[gust_state_index(&self.plant, k)];
                    if dg != 0.0 {
                        y += c * dg;
                    }
                }
                y
            }
            VarKind::GustInput(k) => self.gust_v[k],
            VarKind::Param(p) => p.get(&self.setup),
            VarKind::Trim(i) => self.setup.actuators[i].trim_rad,
            VarKind::Airspeed => self.plant.combined().airspeed_m_s,
        })
    }

    fn set_real(&mut self, vr: Fmi2ValueReference, value: f64) -> Result<(), String> {
        let mode = self.mode;
        let v = self.var(vr).ok_or_else(|| format!("fmi2SetReal: no variable with value reference {vr}"))?;
        let name = &v.name;
        if !value.is_finite() {
            return Err(format!("fmi2SetReal: {name} = {value} is not finite (refused)"));
        }
        match v.kind {
            VarKind::Input(i) => {
                if matches!(mode, Mode::Terminated | Mode::Error) {
                    return Err(format!("fmi2SetReal: {name}: not after fmi2Terminate or an error"));
                }
                let a = &self.setup.actuators[i];
                if !(value >= a.min_rad && value <= a.max_rad) {
                    return Err(format!(
                        "fmi2SetReal: {name} = {value} rad is outside the position limits [{}, {}] (refused; {} is held)",
                        a.min_rad, a.max_rad, self.u[i]
                    ));
                }
                self.u[i] = value;
            }
            VarKind::GustInput(k) => {
                if matches!(mode, Mode::Terminated | Mode::Error) {
                    return Err(format!("fmi2SetReal: {name}: not after fmi2Terminate or an error"));
                }
                self.gust_v[k] = value;
                self.gust_set[k] = true;
            }
            VarKind::Param(p) => {
                if !matches!(mode, Mode::Instantiated | Mode::Initialization) {
                    return Err(format!(
                        "fmi2SetReal: {name} is a fixed parameter: set it before fmi2ExitInitializationMode"
                    ));
                }
                p.set(&mut self.setup, value);
            }
            VarKind::Output(_) => return Err(format!("fmi2SetReal: {name} is an output")),
            VarKind::Trim(_) | VarKind::Airspeed => return Err(format!("fmi2SetReal: {name} is a constant")),
        }
        Ok(())
    }

    /// One entry of fmi2SetRealInputDerivatives: the first derivative of a gust input for the
    /// next doStep; a surface command's is accepted and ignored (the commands are held).
    fn set_input_derivative(&mut self, vr: Fmi2ValueReference, order: c_int, value: f64) -> Result<(), String> {
        let mode = self.mode;
        let v = self
            .var(vr)
            .ok_or_else(|| format!("fmi2SetRealInputDerivatives: no variable with value reference {vr}"))?;
        let name = &v.name;
        if !matches!(v.kind, VarKind::Input(_) | VarKind::GustInput(_)) {
            return Err(format!("fmi2SetRealInputDerivatives: {name} is not an input"));
        }
        if matches!(mode, Mode::Terminated | Mode::Error) {
            return Err(format!("fmi2SetRealInputDerivatives: {name}: not after fmi2Terminate or an error"));
        }
        if order != 1 {
            return Err(format!(
                "fmi2SetRealInputDerivatives: {name}: derivative order {order} (only the first derivative is used)"
            ));
        }
        if !value.is_finite() {
            return Err(format!("fmi2SetRealInputDerivatives: {name}: derivative {value} is not finite (refused)"));
        }
        if let VarKind::GustInput(k) = v.kind {
            self.gust_dv[k] = value;
        }
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64) -> Fmi2Status {
        if self.mode != Mode::Step {
            self.log.error(&format!(
                "fmi2DoStep: not in step mode ({:?}); call fmi2ExitInitializationMode first, or fmi2Reset after an error",
                self.mode
            ));
            return FMI2_ERROR;
        }
        let dt = self.plant.dt_s();
        let n = (h / dt).round();
        if !(h.is_finite() && h > 0.0) || n < 1.0 || (h - n * dt).abs() > STEP_RELATIVE_TOLERANCE * h {
            self.log.error(&format!(
                "fmi2DoStep: communication step {h} s is not a whole multiple of the plant step dt_s = {dt} s \
                 (refused, the state is unchanged)"
            ));
            return FMI2_ERROR;
        }
        let now = self.time();
        if !t.is_finite() || (t - now).abs() > STEP_RELATIVE_TOLERANCE * (now.abs() + h) {
            self.log.error(&format!(
                "fmi2DoStep: currentCommunicationPoint {t} s is not the FMU's time {now} s (the plant cannot go back; \
                 refused, the state is unchanged)"
            ));
            return FMI2_ERROR;
        }
        // The gust angles move to the inputs' (a jump acts as a step of the angle); over the step
        // their rates are the derivatives set for it.
        if !self.gust_v.is_empty() {
            let v_m_s = self.plant.combined().airspeed_m_s;
            let angles = self.plant.gust_angles();
            for (k, &held) in angles.iter().enumerate() {
                self.gust_angle[k] = if self.gust_set[k] { self.gust_v[k] / v_m_s } else { held };
                self.gust_rate[k] = self.gust_dv[k] / v_m_s;
            }
            self.plant.jump_gust_angles(&self.gust_angle);
            self.gust_set.fill(false);
        }
        for _ in 0..n as u64 {
            match self.plant.step_with_gust(&self.u, &self.gust_rate, &mut self.y) {
                StepOutcome::Ok | StepOutcome::Saturated => self.steps += 1,
                StepOutcome::Diverged => {
                    self.held.copy_from_slice(&self.u);
                    self.mode = Mode::Error;
                    self.log.error(&format!(
                        "fmi2DoStep: the plant diverged at t = {} s (state norm above max_state_norm = {}, or not \
                         finite); the outputs hold their last finite values; fmi2Reset restarts from trim",
                        self.time(),
                        self.plant.options().max_state_norm
                    ));
                    return FMI2_ERROR;
                }
                StepOutcome::InvalidInput => {
                    self.log.error("fmi2DoStep: the plant refused the inputs (not finite)");
                    return FMI2_ERROR;
                }
            }
        }
        self.held.copy_from_slice(&self.u);
        self.gust_dv.fill(0.0);
        FMI2_OK
    }
}

fn panic_text(e: &(dyn std::any::Any + Send)) -> String {
    e.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| e.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs `f` on the instance behind `c`, catching panics (logged, `fmi2Error`, instance to the
/// error state).
fn with_instance(c: Fmi2Component, what: &str, f: impl FnOnce(&mut Instance) -> Fmi2Status) -> Fmi2Status {
    let p = c as *mut Instance;
    if p.is_null() {
        return FMI2_ERROR;
    }
    // SAFETY: a non-null component is one fmi2Instantiate returned (the FMI contract).
    match catch_unwind(AssertUnwindSafe(|| f(unsafe { &mut *p }))) {
        Ok(s) => s,
        Err(e) => {
            let msg = panic_text(&*e);
            let _ = catch_unwind(AssertUnwindSafe(|| {
                // SAFETY: as above; the closure's borrow ended with the unwind.
                let inst = unsafe { &mut *p };
                inst.mode = Mode::Error;
                inst.log.error(&format!("{what}: internal error: {msg}"));
            }));
            FMI2_ERROR
        }
    }
}

/// `slice::from_raw_parts` that accepts (null, 0).
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        Some(std::slice::from_raw_parts(p, n))
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        Some(std::slice::from_raw_parts_mut(p, n))
    }
}

unsafe fn c_str<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        CStr::from_ptr(p).to_str().ok()
    }
}

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    fmu_guid: *const c_char,
    fmu_resource_location: *const c_char,
    functions: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    let r = catch_unwind(AssertUnwindSafe(|| {
        let name = c_str(instance_name).unwrap_or("aeroplant");
        let (logger, env) = match functions.as_ref() {
            Some(f) => (f.logger, f.component_environment),
            None => (None, std::ptr::null_mut()),
        };
        let log = Log { logger, env, name: CString::new(name).unwrap_or_default(), on: logging_on != 0 };
        if fmu_type != FMI2_COSIMULATION {
            log.error("fmi2Instantiate: this FMU is co-simulation only (fmuType must be fmi2CoSimulation)");
            return std::ptr::null_mut();
        }
        let (Some(guid), Some(res)) = (c_str(fmu_guid), c_str(fmu_resource_location)) else {
            log.error("fmi2Instantiate: fmuGUID and fmuResourceLocation are required");
            return std::ptr::null_mut();
        };
        match Instance::new(log, guid, res) {
            Ok(inst) => Box::into_raw(inst) as Fmi2Component,
            Err((log, msg)) => {
                log.error(&format!("fmi2Instantiate: {msg}"));
                std::ptr::null_mut()
            }
        }
    }));
    r.unwrap_or(std::ptr::null_mut())
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
    if !c.is_null() {
        // SAFETY: c came from Box::into_raw in fmi2Instantiate and is freed once (FMI contract).
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(c as *mut Instance))));
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Fmi2Component,
    logging_on: Fmi2Boolean,
    _n_categories: usize,
    _categories: *const *const c_char,
) -> Fmi2Status {
    with_instance(c, "fmi2SetDebugLogging", |i| {
        i.log.on = logging_on != 0;
        FMI2_OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: Fmi2Component,
    _tolerance_defined: Fmi2Boolean,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: Fmi2Boolean,
    _stop_time: f64,
) -> Fmi2Status {
    with_instance(c, "fmi2SetupExperiment", |i| {
        if i.mode != Mode::Instantiated {
            i.log.error("fmi2SetupExperiment: only after fmi2Instantiate or fmi2Reset");
            return FMI2_ERROR;
        }
        if !start_time.is_finite() {
            i.log.error(&format!("fmi2SetupExperiment: startTime {start_time} is not finite"));
            return FMI2_ERROR;
        }
        i.start_time = start_time;
        FMI2_OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
    with_instance(c, "fmi2EnterInitializationMode", |i| {
        if i.mode != Mode::Instantiated {
            i.log.error(&format!("fmi2EnterInitializationMode: not after {:?}", i.mode));
            return FMI2_ERROR;
        }
        i.mode = Mode::Initialization;
        FMI2_OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
    with_instance(c, "fmi2ExitInitializationMode", |i| {
        if i.mode != Mode::Initialization {
            i.log.error(&format!("fmi2ExitInitializationMode: not in initialization mode ({:?})", i.mode));
            return FMI2_ERROR;
        }
        match i.apply_parameters() {
            Ok(()) => {
                // The plant starts in the gust field as set: the initial gust angles.
                if !i.gust_v.is_empty() {
                    let v_m_s = i.plant.combined().airspeed_m_s;
                    for k in 0..i.gust_v.len() {
                        i.gust_angle[k] = i.gust_v[k] / v_m_s;
                    }
                    i.plant.set_gust_angles(&i.gust_angle);
                    i.gust_set.fill(false);
                }
                i.mode = Mode::Step;
                FMI2_OK
            }
            Err(e) => {
                i.mode = Mode::Error;
                i.log.error(&format!("fmi2ExitInitializationMode: {e}"));
                FMI2_ERROR
            }
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
    with_instance(c, "fmi2Terminate", |i| {
        i.mode = Mode::Terminated;
        FMI2_OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
    with_instance(c, "fmi2Reset", |i| match i.reset() {
        Ok(()) => {
            i.log.info("reset to trim");
            FMI2_OK
        }
        Err(e) => {
            i.mode = Mode::Error;
            i.log.error(&format!("fmi2Reset: {e}"));
            FMI2_ERROR
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut f64,
) -> Fmi2Status {
    with_instance(c, "fmi2GetReal", |i| {
        let (Some(vr), Some(out)) = (slice(vr, nvr), slice_mut(value, nvr)) else {
            i.log.error("fmi2GetReal: null array");
            return FMI2_ERROR;
        };
        for (o, &r) in out.iter_mut().zip(vr) {
            match i.get_real(r) {
                Ok(v) => *o = v,
                Err(e) => {
                    i.log.error(&e);
                    return FMI2_ERROR;
                }
            }
        }
        FMI2_OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const f64,
) -> Fmi2Status {
    with_instance(c, "fmi2SetReal", |i| {
        let (Some(vr), Some(vals)) = (slice(vr, nvr), slice(value, nvr)) else {
            i.log.error("fmi2SetReal: null array");
            return FMI2_ERROR;
        };
        let mut status = FMI2_OK;
        for (&r, &v) in vr.iter().zip(vals) {
            if let Err(e) = i.set_real(r, v) {
                i.log.error(&e);
                status = FMI2_ERROR;
            }
        }
        status
    })
}

/// Get/set of a type this FMU has no variables of: only the empty call succeeds.
fn no_variables(c: Fmi2Component, what: &str, nvr: usize) -> Fmi2Status {
    with_instance(c, what, |i| {
        if nvr == 0 {
            FMI2_OK
        } else {
            i.log.error(&format!("{what}: this FMU has only Real variables"));
            FMI2_ERROR
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(c: Fmi2Component, _vr: *const u32, nvr: usize, _v: *mut c_int) -> Fmi2Status {
    no_variables(c, "fmi2GetInteger", nvr)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(c: Fmi2Component, _vr: *const u32, nvr: usize, _v: *mut c_int) -> Fmi2Status {
    no_variables(c, "fmi2GetBoolean", nvr)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: Fmi2Component,
    _vr: *const u32,
    nvr: usize,
    _v: *mut *const c_char,
) -> Fmi2Status {
    no_variables(c, "fmi2GetString", nvr)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(c: Fmi2Component, _vr: *const u32, nvr: usize, _v: *const c_int) -> Fmi2Status {
    no_variables(c, "fmi2SetInteger", nvr)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(c: Fmi2Component, _vr: *const u32, nvr: usize, _v: *const c_int) -> Fmi2Status {
    no_variables(c, "fmi2SetBoolean", nvr)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: Fmi2Component,
    _vr: *const u32,
    nvr: usize,
    _v: *const *const c_char,
) -> Fmi2Status {
    no_variables(c, "fmi2SetString", nvr)
}

/// A capability modelDescription.xml declares absent.
fn unsupported(c: Fmi2Component, what: &str) -> Fmi2Status {
    with_instance(c, what, |i| {
        i.log.error(&format!("{what}: not supported by this FMU (see modelDescription.xml capabilities)"));
        FMI2_ERROR
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: Fmi2Component, _s: *mut *mut c_void) -> Fmi2Status {
    unsupported(c, "fmi2GetFMUstate")
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: Fmi2Component, _s: *mut c_void) -> Fmi2Status {
    unsupported(c, "fmi2SetFMUstate")
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: Fmi2Component, _s: *mut *mut c_void) -> Fmi2Status {
    unsupported(c, "fmi2FreeFMUstate")
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: Fmi2Component, _s: *mut c_void, _n: *mut usize) -> Fmi2Status {
    unsupported(c, "fmi2SerializedFMUstateSize")
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: Fmi2Component,
    _s: *mut c_void,
    _b: *mut c_char,
    _n: usize,
) -> Fmi2Status {
    unsupported(c, "fmi2SerializeFMUstate")
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: Fmi2Component,
    _b: *const c_char,
    _n: usize,
    _s: *mut *mut c_void,
) -> Fmi2Status {
    unsupported(c, "fmi2DeSerializeFMUstate")
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: Fmi2Component,
    _vu: *const u32,
    _nu: usize,
    _vk: *const u32,
    _nk: usize,
    _dvk: *const f64,
    _dvu: *mut f64,
) -> Fmi2Status {
    unsupported(c, "fmi2GetDirectionalDerivative")
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: Fmi2Component,
    vr: *const u32,
    nvr: usize,
    order: *const c_int,
    value: *const f64,
) -> Fmi2Status {
    with_instance(c, "fmi2SetRealInputDerivatives", |i| {
        let (Some(vr), Some(order), Some(vals)) = (slice(vr, nvr), slice(order, nvr), slice(value, nvr)) else {
            i.log.error("fmi2SetRealInputDerivatives: null array");
            return FMI2_ERROR;
        };
        let mut status = FMI2_OK;
        for ((&r, &o), &v) in vr.iter().zip(order).zip(vals) {
            if let Err(e) = i.set_input_derivative(r, o, v) {
                i.log.error(&e);
                status = FMI2_ERROR;
            }
        }
        status
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: Fmi2Component,
    _vr: *const u32,
    _nvr: usize,
    _order: *const c_int,
    _v: *mut f64,
) -> Fmi2Status {
    unsupported(c, "fmi2GetRealOutputDerivatives")
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: Fmi2Component,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior: Fmi2Boolean,
) -> Fmi2Status {
    with_instance(c, "fmi2DoStep", |i| i.do_step(current_communication_point, communication_step_size))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: Fmi2Component) -> Fmi2Status {
    with_instance(c, "fmi2CancelStep", |i| {
        i.log.warning("fmi2CancelStep: doStep is synchronous here; nothing to cancel");
        FMI2_WARNING
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(c: Fmi2Component, _kind: c_int, _value: *mut Fmi2Status) -> Fmi2Status {
    with_instance(c, "fmi2GetStatus", |i| {
        i.log.warning("fmi2GetStatus: doStep is synchronous here; no pending status");
        FMI2_DISCARD
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: Fmi2Component, kind: c_int, value: *mut f64) -> Fmi2Status {
    with_instance(c, "fmi2GetRealStatus", |i| {
        if kind == FMI2_LAST_SUCCESSFUL_TIME && !value.is_null() {
            // SAFETY: a non-null out pointer (FMI contract).
            unsafe { *value = i.time() };
            FMI2_OK
        } else {
            FMI2_DISCARD
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(c: Fmi2Component, _kind: c_int, _value: *mut c_int) -> Fmi2Status {
    with_instance(c, "fmi2GetIntegerStatus", |_| FMI2_DISCARD)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(c: Fmi2Component, kind: c_int, value: *mut Fmi2Boolean) -> Fmi2Status {
    with_instance(c, "fmi2GetBooleanStatus", |i| {
        if kind == FMI2_TERMINATED && !value.is_null() {
            // SAFETY: a non-null out pointer (FMI contract).
            unsafe { *value = (i.mode == Mode::Terminated) as Fmi2Boolean };
            FMI2_OK
        } else {
            FMI2_DISCARD
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(c: Fmi2Component, _kind: c_int, _value: *mut *const c_char) -> Fmi2Status {
    with_instance(c, "fmi2GetStringStatus", |_| FMI2_DISCARD)
}

#[cfg(test)]
mod tests {
    use super::resource_dir;
    use std::path::PathBuf;

    #[test]
    fn resource_uris() {
        assert_eq!(resource_dir("file:///tmp/a%20b/resources"), PathBuf::from("/tmp/a b/resources"));
        assert_eq!(resource_dir("file://localhost/tmp/x"), PathBuf::from("/tmp/x"));
        assert_eq!(resource_dir("file:/tmp/x/"), PathBuf::from("/tmp/x/"));
        assert_eq!(resource_dir("/tmp/x"), PathBuf::from("/tmp/x"));
        assert_eq!(resource_dir("file:///tmp/100%"), PathBuf::from("/tmp/100%"));
    }
}
