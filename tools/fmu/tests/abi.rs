//! The FMI 2.0 ABI of this crate called directly, as an importer calls it, on a small model with
//! a direct feedthrough (a second-order actuator's δ̈ into an output) and on one with a gust axis:
//! no allocation in fmi2SetReal / fmi2SetRealInputDerivatives / fmi2DoStep / fmi2GetReal (a
//! counting global allocator, so this is a test binary of its own), the feedthrough declared in
//! modelDescription.xml and served between steps, the gust input's jump and derivative against
//! the plant stepped directly, the fixed parameters applied at fmi2ExitInitializationMode,
//! independent instances, and what is refused.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::{CStr, CString};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

use aeroplant::artifact::{ModelArtifact, Provenance};
use aeroplant::fmu::{
    model_description, variables, ActuatorSetup, DynamicsSetup, FmuSetup, VarKind, MODEL_FILE, SETUP_FILE, SETUP_FORMAT,
};
use aeroplant::plant::synthetic::model_from_matrices;
use aeroplant_fmu::*;
use nalgebra::DMatrix;

struct Counting;

static ALLOCS: AtomicU64 = AtomicU64::new(0);
thread_local! {
    static TRACK: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if TRACK.with(|t| t.get()) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if TRACK.with(|t| t.get()) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count<R>(f: impl FnOnce() -> R) -> (u64, R) {
    let before = ALLOCS.load(Ordering::SeqCst);
    TRACK.with(|t| t.set(true));
    let r = f();
    TRACK.with(|t| t.set(false));
    (ALLOCS.load(Ordering::SeqCst) - before, r)
}

/// Two states, one surface; output y1 sees the actuator's δ̈ directly (D ≠ 0 once combined with
/// a second-order actuator, whose δ̈ has a feedthrough from the command).
fn artifact() -> ModelArtifact {
    let a = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, -2.0]);
    let b = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.5]);
    let c = DMatrix::identity(2, 2);
    let d = DMatrix::from_row_slice(2, 3, &[0.0, 0.0, 0.0, 0.0, 0.0, 0.1]);
    artifact_of(model_from_matrices(a, b, c, d))
}

fn artifact_of(model: aeroplant::statespace::ContinuousModel) -> ModelArtifact {
    let provenance = Provenance {
        case: "abi-test".into(),
        case_dir: ".".into(),
        case_hash: "0".into(),
        scenario: "test".into(),
        modes: vec![],
        n_lag_states: 0,
        fit_method: None,
        lag_roots: vec![],
        fit_max_error: None,
        fit_choices: None,
        gate: None,
        gust_fit: None,
        generator: "abi test".into(),
    };
    ModelArtifact::new(provenance, model)
}

struct Fmu {
    dir: PathBuf,
    setup: FmuSetup,
    xml: String,
}

fn fmu(tag: &str) -> Fmu {
    fmu_of(tag, artifact(), DynamicsSetup::Second { bandwidth_rad_s: 30.0, zeta: 0.7 })
}

fn fmu_of(tag: &str, art: ModelArtifact, dynamics: DynamicsSetup) -> Fmu {
    let setup = FmuSetup {
        format: SETUP_FORMAT.into(),
        model_hash: art.model_hash(),
        dt_s: 1e-3,
        allow_unstable: false,
        max_state_norm: 1e8,
        actuators: vec![ActuatorSetup {
            surface: "s0".into(),
            dynamics,
            min_rad: -0.3,
            max_rad: 0.3,
            rate_rad_s: 2.0,
            trim_rad: 0.01,
        }],
    };
    let plant = setup.build_plant(&art.model).unwrap();
    let xml = model_description(&art, &plant, &setup);
    let dir = std::env::temp_dir().join(format!("aeroplant-fmu-abi-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    art.write(&dir.join(MODEL_FILE)).unwrap();
    std::fs::write(dir.join(SETUP_FILE), setup.to_json()).unwrap();
    Fmu { dir, setup, xml }
}

impl Fmu {
    fn instantiate(&self, guid: &str, kind: i32) -> Fmi2Component {
        let cb = Fmi2CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: std::ptr::null_mut(),
        };
        let name = CString::new("abi").unwrap();
        let guid = CString::new(guid).unwrap();
        let res = CString::new(format!("file://{}", self.dir.display())).unwrap();
        unsafe { fmi2Instantiate(name.as_ptr(), kind, guid.as_ptr(), res.as_ptr(), &cb, 0, 0) }
    }

    /// Instantiated and initialised, in step mode.
    fn ready(&self) -> Fmi2Component {
        let c = self.instantiate(&self.setup.guid(), 1);
        assert!(!c.is_null());
        unsafe {
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), FMI2_OK);
            assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
            assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK);
        }
        c
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn get(c: Fmi2Component, vr: u32) -> f64 {
    let mut v = [f64::NAN];
    assert_eq!(unsafe { fmi2GetReal(c, &vr, 1, v.as_mut_ptr()) }, FMI2_OK);
    v[0]
}

fn set(c: Fmi2Component, vr: u32, v: f64) -> Fmi2Status {
    unsafe { fmi2SetReal(c, &vr, 1, &v) }
}

// Value references of the test model (inputs, then outputs, then parameters; see aeroplant::fmu).
const U: u32 = 0;
const Y0: u32 = 1;
const Y1: u32 = 2;
const DELTA: u32 = 3;
const DT: u32 = 4;
const BANDWIDTH: u32 = 5;
const ZETA: u32 = 6;

#[test]
fn the_value_references_are_the_table() {
    let f = fmu("table");
    let art = artifact();
    let plant = f.setup.build_plant(&art.model).unwrap();
    let v = variables(&plant, &f.setup);
    let names: Vec<&str> = v.iter().map(|x| x.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "delta_cmd_s0",
            "y0",
            "y1",
            "delta_s0",
            "dt_s",
            "actuator_s0_bandwidth_rad_s",
            "actuator_s0_zeta",
            "actuator_s0_min_rad",
            "actuator_s0_max_rad",
            "actuator_s0_rate_rad_s",
            "actuator_s0_trim_rad"
        ]
    );
    assert_eq!(v[U as usize].kind, VarKind::Input(0));
    assert_eq!(v[Y1 as usize].kind, VarKind::Output(1));
    assert_eq!(v[DT as usize].start, Some(1e-3));
    assert_eq!(v[U as usize].start, Some(0.01), "inputs start at the trim command");
}

#[test]
fn feedthrough_is_declared_and_served_between_steps() {
    let f = fmu("feed");
    // y1 (index 3) depends on the input (index 1); y0 and delta_s0 do not. At initialisation y1
    // also depends on the actuator's ωn and ζ (indices 6, 7).
    assert!(
        f.xml.contains(
            r#"<Outputs>
      <Unknown index="2" dependencies=""/>
      <Unknown index="3" dependencies="1"/>
      <Unknown index="4" dependencies=""/>
    </Outputs>"#
        ),
        "{}",
        f.xml
    );
    assert!(f.xml.contains(r#"<Unknown index="3" dependencies="1 6 7"/>"#), "{}", f.xml);
    let c = f.ready();
    for _ in 0..10 {
        assert_eq!(unsafe { fmi2DoStep(c, get_time(c), 1e-3, 1) }, FMI2_OK);
    }
    let (y0, y1) = (get(c, Y0), get(c, Y1));
    assert_eq!(y1, 0.0, "at trim");
    assert_eq!(set(c, U, 0.11), FMI2_OK);
    // D = 0.1 · ωn² on y1, from the input only: y1 moves at once, y0 does not.
    let d = 0.1 * 30.0 * 30.0;
    assert!((get(c, Y1) - (y1 + d * 0.1)).abs() < 1e-12, "{}", get(c, Y1));
    assert_eq!(get(c, Y0), y0);
    unsafe {
        fmi2Terminate(c);
        fmi2FreeInstance(c);
    }
    // In initialization mode the outputs follow the parameters set so far: ωn = 40 rad/s.
    let c = f.instantiate(&f.setup.guid(), 1);
    unsafe {
        assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
        assert_eq!(set(c, BANDWIDTH, 40.0), FMI2_OK);
        assert_eq!(set(c, U, 0.11), FMI2_OK);
        assert!((get(c, Y1) - 0.1 * 40.0 * 40.0 * 0.1).abs() < 1e-12, "{}", get(c, Y1));
        assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK);
        fmi2FreeInstance(c);
    }
}

fn get_time(c: Fmi2Component) -> f64 {
    let mut t = f64::NAN;
    assert_eq!(unsafe { fmi2GetRealStatus(c, FMI2_LAST_SUCCESSFUL_TIME, &mut t) }, FMI2_OK);
    t
}

#[test]
fn set_do_step_get_allocate_nothing() {
    let f = fmu("alloc");
    let c = f.ready();
    let out_vr = [Y0, Y1, DELTA];
    let mut y = [0.0; 3];
    let mut t = 0.0;
    // Warm up, then count over many communication steps of 1 and 5 plant steps.
    for k in 0..10 {
        set(c, U, 0.01 + 0.001 * k as f64);
        assert_eq!(unsafe { fmi2DoStep(c, t, 1e-3, 1) }, FMI2_OK);
        t += 1e-3;
    }
    let (n, ok) = count(|| {
        let mut ok = true;
        for k in 0..2000 {
            let u = 0.01 + 0.05 * ((k as f64) * 0.01).sin();
            ok &= set(c, U, u) == FMI2_OK;
            let h = if k % 2 == 0 { 1e-3 } else { 5e-3 };
            ok &= unsafe { fmi2DoStep(c, t, h, 1) } == FMI2_OK;
            t += h;
            ok &= unsafe { fmi2GetReal(c, out_vr.as_ptr(), 3, y.as_mut_ptr()) } == FMI2_OK;
        }
        ok
    });
    assert!(ok);
    assert_eq!(n, 0, "allocations in set/doStep/get");
    assert!(y[2] != 0.01, "the actuator moved");
    unsafe {
        fmi2Terminate(c);
        fmi2FreeInstance(c);
    }
}

#[test]
fn fixed_parameters_apply_at_exit_initialization() {
    let f = fmu("params");
    let c = f.instantiate(&f.setup.guid(), 1);
    assert!(!c.is_null());
    unsafe {
        assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
        assert_eq!(set(c, DT, 2e-3), FMI2_OK);
        assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK);
        assert_eq!(get(c, DT), 2e-3);
        assert_eq!(fmi2DoStep(c, 0.0, 1e-3, 1), FMI2_ERROR, "1 ms is not a multiple of the new 2 ms");
        assert_eq!(set(c, U, 0.2), FMI2_OK);
        assert_eq!(fmi2DoStep(c, 0.0, 4e-3, 1), FMI2_OK);
        assert_eq!(set(c, DT, 1e-3), FMI2_ERROR, "fixed: not in step mode");
    }
    // The same as a plant built with dt = 2 ms, stepped twice.
    let mut s2 = f.setup.clone();
    s2.dt_s = 2e-3;
    let mut p = s2.build_plant(&artifact().model).unwrap();
    let mut y = vec![0.0; p.n_outputs()];
    p.step(&[0.2], &mut y);
    p.step(&[0.2], &mut y);
    assert_eq!([get(c, Y0), get(c, Y1), get(c, DELTA)], [y[0], y[1], y[2]]);
    // fmi2Reset returns to the exported parameters.
    unsafe {
        assert_eq!(fmi2Reset(c), FMI2_OK);
        assert_eq!(get(c, DT), 1e-3);
        assert_eq!(get(c, U), 0.01);
        // An invalid parameter is refused when the plant is rebuilt.
        assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
        assert_eq!(set(c, ZETA, -1.0), FMI2_OK);
        assert_eq!(fmi2ExitInitializationMode(c), FMI2_ERROR);
        assert_eq!(fmi2DoStep(c, 0.0, 1e-3, 1), FMI2_ERROR);
        assert_eq!(fmi2Reset(c), FMI2_OK);
        fmi2FreeInstance(c);
    }
}

#[test]
fn refused_calls() {
    let f = fmu("refused");
    assert!(f.instantiate("{00000000-0000-0000-0000-000000000000}", 1).is_null(), "wrong GUID");
    assert!(f.instantiate(&f.setup.guid(), 0).is_null(), "model exchange");
    let null = std::ptr::null_mut();
    unsafe {
        assert_eq!(fmi2DoStep(null, 0.0, 1e-3, 1), FMI2_ERROR);
        assert_eq!(fmi2SetReal(null, &U, 1, &0.0), FMI2_ERROR);
        fmi2FreeInstance(null);
        assert_eq!(CStr::from_ptr(fmi2GetVersion()).to_str(), Ok("2.0"));
        assert_eq!(CStr::from_ptr(fmi2GetTypesPlatform()).to_str(), Ok("default"));
    }
    let c = f.instantiate(&f.setup.guid(), 1);
    unsafe {
        assert_eq!(fmi2DoStep(c, 0.0, 1e-3, 1), FMI2_ERROR, "before initialisation");
        assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
        assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK);
        assert_eq!(set(c, U, f64::NAN), FMI2_ERROR);
        assert_eq!(set(c, U, 0.5), FMI2_ERROR, "outside the limits");
        assert_eq!(get(c, U), 0.01, "the last value is held");
        assert_eq!(set(c, Y0, 1.0), FMI2_ERROR, "an output");
        assert_eq!(set(c, 99, 1.0), FMI2_ERROR, "no such variable");
        assert_eq!(fmi2DoStep(c, 0.0, 0.0, 1), FMI2_ERROR);
        assert_eq!(fmi2DoStep(c, 0.0, -1e-3, 1), FMI2_ERROR);
        assert_eq!(fmi2DoStep(c, 0.0, 2.5e-3, 1), FMI2_ERROR);
        assert_eq!(fmi2DoStep(c, 1.0, 1e-3, 1), FMI2_ERROR, "not the FMU's time");
        assert_eq!(fmi2DoStep(c, 0.0, 3e-3 * (1.0 + 1e-12), 1), FMI2_OK, "within the tolerance");
        assert_eq!(fmi2GetFMUstate(c, &mut std::ptr::null_mut()), FMI2_ERROR);
        fmi2Terminate(c);
        fmi2FreeInstance(c);
    }
}

/// Two states, one surface `s0` and one gust axis `w_gust` (channels [δ, g, δ̇, ġ, δ̈, g̈]):
/// x0 driven by δ, x1 by the gust angle (2) and its rate (0.5); y1 = x1 + 0.3 g + 0.1 ġ.
/// Airspeed 20 m/s. With a third-order actuator the surface has no feedthrough.
fn gust_artifact() -> ModelArtifact {
    let a = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, -2.0]);
    let b = DMatrix::from_row_slice(2, 6, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.5, 0.0, 0.0]);
    let c = DMatrix::identity(2, 2);
    let d = DMatrix::from_row_slice(2, 6, &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.0, 0.1, 0.0, 0.0]);
    let mut model = model_from_matrices(a, b, c, d);
    model.surfaces = vec!["s0".into()];
    model.gusts = vec!["w_gust".into()];
    model.trim.v_m_s = AIRSPEED;
    artifact_of(model)
}

const AIRSPEED: f64 = 20.0;

fn gust_fmu(tag: &str) -> Fmu {
    fmu_of(tag, gust_artifact(), DynamicsSetup::Butterworth3 { bandwidth_rad_s: 20.0 })
}

/// The gust model's plant, built as the FMU builds it.
fn gust_plant(f: &Fmu) -> aeroplant::plant::DiscretePlant {
    f.setup.build_plant(&gust_artifact().model).unwrap()
}

// Value references of the gust model.
const GU: u32 = 0;
const GV: u32 = 1;
const GY0: u32 = 2;
const GY1: u32 = 3;
const GDELTA: u32 = 4;
const GANGLE: u32 = 5;
const GAIRSPEED: u32 = 12;

fn set_der(c: Fmi2Component, vr: u32, order: i32, v: f64) -> Fmi2Status {
    unsafe { fmi2SetRealInputDerivatives(c, &vr, 1, &order, &v) }
}

fn gust_outputs(c: Fmi2Component) -> [f64; 4] {
    [get(c, GY0), get(c, GY1), get(c, GDELTA), get(c, GANGLE)]
}

#[test]
fn gust_inputs_are_declared() {
    let f = gust_fmu("gust-table");
    let plant = gust_plant(&f);
    let v = variables(&plant, &f.setup);
    let names: Vec<&str> = v.iter().map(|x| x.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "delta_cmd_s0",
            "w_gust_m_s",
            "y0",
            "y1",
            "delta_s0",
            "w_gust",
            "dt_s",
            "actuator_s0_bandwidth_rad_s",
            "actuator_s0_min_rad",
            "actuator_s0_max_rad",
            "actuator_s0_rate_rad_s",
            "actuator_s0_trim_rad",
            "airspeed_m_s"
        ]
    );
    assert_eq!(v[GV as usize].kind, VarKind::GustInput(0));
    assert_eq!(v[GV as usize].start, Some(0.0));
    assert_eq!(v[GAIRSPEED as usize].start, Some(AIRSPEED));
    assert!(f.xml.contains(r#"canInterpolateInputs="true""#), "{}", f.xml);
    assert!(
        f.xml.contains(r#"name="w_gust_m_s" valueReference="1" description="vertical gust velocity, positive up"#),
        "{}",
        f.xml
    );
    assert!(f.xml.contains(r#"causality="input" variability="continuous"><Real unit="m/s" start="0.0"/>"#));
    // Step mode: a new value is a jump of the angle, ∂y/∂g = C·b_ġ: y1 = 0.5 (x1 ← ġ) + 0.3 (D on
    // g), the angle output 1; y0 and delta_s0 nothing. At initialisation the initial angle: y1 0.3.
    assert!(
        f.xml.contains(
            r#"<Outputs>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies="2"/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies="2"/>
    </Outputs>"#
        ),
        "{}",
        f.xml
    );
    let gf = aeroplant::fmu::gust_feedthrough(&plant);
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(gf.step.len() == 2 && gf.step[0].0 == 1 && close(gf.step[0].2, 0.8), "{gf:?}");
    assert!(gf.step[1].0 == 3 && close(gf.step[1].2, 1.0), "{gf:?}");
    assert!(gf.init.len() == 2 && close(gf.init[0].2, 0.3) && close(gf.init[1].2, 1.0), "{gf:?}");
}

/// The gust input through the ABI is the plant driven directly: the initial angle at
/// exitInitializationMode, a jump at each doStep (served by fmi2GetReal before it), the
/// derivative as the rate over one doStep only, zero-order hold without one.
#[test]
fn gust_input_is_the_plant_driven_directly() {
    let f = gust_fmu("gust-served");
    let mut p = gust_plant(&f);
    let mut y = vec![0.0; p.n_outputs()];
    let trim = [0.01];
    let c = f.instantiate(&f.setup.guid(), 1);
    unsafe {
        assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
        assert_eq!(set(c, GV, 4.0), FMI2_OK);
        // Initialization mode: the initial angle 4/20 = 0.2, y1 = 0.3·0.2.
        assert!((get(c, GANGLE) - 0.2).abs() < 1e-15 && (get(c, GY1) - 0.06).abs() < 1e-15);
        assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK);
    }
    p.set_gust_angles(&[4.0 / AIRSPEED]);
    assert_eq!(gust_outputs(c), [p.outputs()[0], p.outputs()[1], p.outputs()[2], p.outputs()[3]]);
    // Step mode: 6 m/s is a jump of 0.1 rad; before the step y1 shows it (0.06 + 0.8·0.1).
    assert_eq!(set(c, GV, 6.0), FMI2_OK);
    assert!((get(c, GANGLE) - 0.3).abs() < 1e-15, "{}", get(c, GANGLE));
    assert!((get(c, GY1) - 0.14).abs() < 1e-15, "{}", get(c, GY1));
    assert_eq!(unsafe { fmi2DoStep(c, 0.0, 1e-3, 1) }, FMI2_OK);
    p.jump_gust_angles(&[6.0 / AIRSPEED]);
    p.step_with_gust(&trim, &[0.0], &mut y);
    assert_eq!(gust_outputs(c), [y[0], y[1], y[2], y[3]], "zero-order hold: the plant with rate 0");
    assert!(y[1] > 0.14, "the gust moved x1 ({})", y[1]);
    // A derivative of 2 m/s² over a step of 5 ms: the rate 2/20 rad/s for 5 plant steps.
    assert_eq!(set_der(c, GV, 1, 2.0), FMI2_OK);
    assert_eq!(unsafe { fmi2DoStep(c, 1e-3, 5e-3, 1) }, FMI2_OK);
    for _ in 0..5 {
        p.step_with_gust(&trim, &[2.0 / AIRSPEED], &mut y);
    }
    assert_eq!(gust_outputs(c), [y[0], y[1], y[2], y[3]], "derivative: the plant with that rate");
    assert!((y[3] - (0.3 + 0.1 * 5e-3)).abs() < 1e-15, "the angle ramped: {}", y[3]);
    // Not set again: the angle stays where the ramp took it, and the derivative was for one step
    // only. Set again (the same 6 m/s): the angle jumps back to 0.3 at the next doStep.
    assert_eq!(unsafe { fmi2DoStep(c, 6e-3, 1e-3, 1) }, FMI2_OK);
    p.step_with_gust(&trim, &[0.0], &mut y);
    assert_eq!(gust_outputs(c), [y[0], y[1], y[2], y[3]]);
    assert_eq!(set(c, GV, 6.0), FMI2_OK);
    assert!((get(c, GANGLE) - 0.3).abs() < 1e-15);
    assert_eq!(unsafe { fmi2DoStep(c, 7e-3, 1e-3, 1) }, FMI2_OK);
    p.jump_gust_angles(&[6.0 / AIRSPEED]);
    p.step_with_gust(&trim, &[0.0], &mut y);
    assert_eq!(gust_outputs(c), [y[0], y[1], y[2], y[3]]);
    // A surface command's derivative is accepted and ignored; what is refused.
    assert_eq!(set_der(c, GU, 1, 5.0), FMI2_OK);
    assert_eq!(set_der(c, GV, 2, 1.0), FMI2_ERROR, "second derivative");
    assert_eq!(set_der(c, GV, 1, f64::NAN), FMI2_ERROR);
    assert_eq!(set_der(c, GY1, 1, 1.0), FMI2_ERROR, "an output");
    assert_eq!(set_der(c, 99, 1, 1.0), FMI2_ERROR, "no such variable");
    assert_eq!(unsafe { fmi2SetRealInputDerivatives(c, std::ptr::null(), 1, &1, &1.0) }, FMI2_ERROR);
    assert_eq!(set(c, GV, f64::INFINITY), FMI2_ERROR);
    assert_eq!(get(c, GV), 6.0, "the last value is held");
    assert_eq!(set(c, GAIRSPEED, 30.0), FMI2_ERROR, "a constant");
    assert_eq!(get(c, GAIRSPEED), AIRSPEED);
    assert_eq!(unsafe { fmi2DoStep(c, 8e-3, 1e-3, 1) }, FMI2_OK);
    p.step_with_gust(&trim, &[0.0], &mut y);
    assert_eq!(gust_outputs(c), [y[0], y[1], y[2], y[3]], "the refused derivatives changed nothing");
    // fmi2Reset: calm air again.
    unsafe {
        assert_eq!(fmi2Reset(c), FMI2_OK);
        assert_eq!(get(c, GV), 0.0);
        assert_eq!(get(c, GANGLE), 0.0);
        fmi2FreeInstance(c);
    }
}

/// Two instances with different gusts, stepped alternately, each equal to its run alone.
#[test]
fn gust_instances_are_independent() {
    let f = gust_fmu("gust-instances");
    let gust = |k: usize, amp: f64| amp * (1.0 - (k as f64 * 0.05).cos());
    let run = |cs: &[(Fmi2Component, f64)], n: usize| -> Vec<Vec<[f64; 4]>> {
        let mut out = vec![Vec::new(); cs.len()];
        for k in 0..n {
            for (o, &(c, amp)) in out.iter_mut().zip(cs) {
                assert_eq!(set(c, GV, gust(k, amp)), FMI2_OK);
                assert_eq!(set_der(c, GV, 1, (gust(k + 1, amp) - gust(k, amp)) / 1e-3), FMI2_OK);
                assert_eq!(unsafe { fmi2DoStep(c, k as f64 * 1e-3, 1e-3, 1) }, FMI2_OK);
                o.push(gust_outputs(c));
            }
        }
        out
    };
    let (a, b) = (f.ready(), f.ready());
    let together = run(&[(a, 3.0), (b, -5.0)], 300);
    let (a2, b2) = (f.ready(), f.ready());
    let alone_a = run(&[(a2, 3.0)], 300);
    let alone_b = run(&[(b2, -5.0)], 300);
    assert_eq!(together[0], alone_a[0]);
    assert_eq!(together[1], alone_b[0]);
    assert_ne!(together[0], together[1]);
    for c in [a, b, a2, b2] {
        unsafe { fmi2FreeInstance(c) };
    }
}

#[test]
fn gust_set_derivative_do_step_get_allocate_nothing() {
    let f = gust_fmu("gust-alloc");
    let c = f.ready();
    let out_vr = [GY0, GY1, GDELTA, GANGLE];
    let mut y = [0.0; 4];
    let mut t = 0.0;
    for k in 0..10 {
        set(c, GV, 0.1 * k as f64);
        assert_eq!(unsafe { fmi2DoStep(c, t, 1e-3, 1) }, FMI2_OK);
        t += 1e-3;
    }
    let (n, ok) = count(|| {
        let mut ok = true;
        for k in 0..2000 {
            let v = 3.0 * ((k as f64) * 0.01).sin();
            ok &= set(c, GU, 0.01 + 0.02 * ((k as f64) * 0.02).sin()) == FMI2_OK;
            ok &= set(c, GV, v) == FMI2_OK;
            if k % 3 != 0 {
                ok &= set_der(c, GV, 1, 0.03 * ((k as f64) * 0.01).cos() / 1e-3) == FMI2_OK;
            }
            let h = if k % 2 == 0 { 1e-3 } else { 5e-3 };
            ok &= unsafe { fmi2DoStep(c, t, h, 1) } == FMI2_OK;
            t += h;
            ok &= unsafe { fmi2GetReal(c, out_vr.as_ptr(), 4, y.as_mut_ptr()) } == FMI2_OK;
        }
        ok
    });
    assert!(ok);
    assert_eq!(n, 0, "allocations in set/setDerivatives/doStep/get with a gust input");
    assert!(y[3] != 0.0 && y[1] != 0.0, "the gust moved the plant");
    unsafe {
        fmi2Terminate(c);
        fmi2FreeInstance(c);
    }
}

/// A 1 − cos gust fed through the FMU's gust velocity input, set at every communication point
/// with its first derivative over the step, is `simulate_through` of the same gust (the
/// offline run with the daemon's gust sequence: the angle piecewise linear between the samples
/// at the step ends), to rounding; with a surface command change in the middle, so the surface
/// and the gust act together. Communication step = the plant step (a longer one gives the
/// importer's own linear interpolation of its samples over the whole step, not the plant's).
#[test]
fn gust_velocity_with_its_derivative_is_simulate_through_the_same_gust() {
    use aeroplant::disturbance::{Disturbances, GustAxis, OneMinusCosine};
    use aeroplant::plant::gust_input::GustInput;
    use aeroplant::runtime::simulate::simulate_through;
    use aeroplant::runtime::Inputs;

    let f = gust_fmu("gust-simulate");
    let gust = OneMinusCosine::new(GustAxis::Vertical, 0.5, 3.0, 0.01).unwrap(); // 50 ms long at 20 m/s
    let n = 120usize;
    let cmds: Vec<Vec<f64>> = (0..n).map(|k| vec![if k < 40 { 0.01 } else { 0.03 }]).collect();
    let mut p = gust_plant(&f);
    let dt = p.dt_s();
    let mut d = Disturbances::new(AIRSPEED, None).unwrap();
    d.schedule_gust(gust).unwrap();
    let mut gi = GustInput::new(d, p.gusts(), dt).unwrap();
    let sim = simulate_through(&mut p, Inputs::Rows(&cmds), n as u64, Some(&mut gi)).unwrap();
    assert_eq!(sim.rows.len(), n);
    let w = |k: usize| gust.velocity_m_s(k as f64 * dt, AIRSPEED);
    let peak = sim.rows.iter().map(|r| r.y[1].abs()).fold(0.0, f64::max);
    assert!(peak > 0.05, "the gust moved y1 ({peak})");

    {
        let m = 1usize;
        let c = f.instantiate(&f.setup.guid(), 1);
        let h = m as f64 * dt;
        let mut worst = 0.0f64;
        unsafe {
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), FMI2_OK);
            assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
            assert_eq!(set(c, GV, w(0)), FMI2_OK);
            assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK);
            for j in 0..n / m {
                let k = j * m;
                assert_eq!(set(c, GU, cmds[k][0]), FMI2_OK);
                if j > 0 {
                    assert_eq!(set(c, GV, w(k)), FMI2_OK);
                }
                assert_eq!(set_der(c, GV, 1, (w(k + m) - w(k)) / h), FMI2_OK);
                assert_eq!(fmi2DoStep(c, k as f64 * dt, h, 1), FMI2_OK);
                let row = &sim.rows[k + m - 1];
                let got = gust_outputs(c);
                for (i, g) in got.iter().enumerate() {
                    worst = worst.max((g - row.y[i]).abs());
                }
            }
            fmi2FreeInstance(c);
        }
        assert!(worst <= 1e-12 * peak, "max |FMU - simulate| {worst:e} (peak {peak})");
        eprintln!("communication step {m} x dt: max |FMU - simulate| = {worst:e} (peak y1 {peak})");
    }
}
