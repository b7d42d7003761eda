//! Cost of one FMU communication step, through the FMI 2.0 C ABI of this crate (the functions an
//! importer calls), next to the plant's own step. Prints a table and the machine.
//!
//! `cargo run --release -p aeroplant-fmu --bin bench_fmu -- [MODEL.json] [--steps N]`
//!
//! The model is an artifact of `aeroplant assemble` (default: the bundled male-uav case,
//! aeroelastic, 6 elastic modes, assembled here); the plant is built as `aeroplant simulate`
//! and `aeroplant fmu` build it (built-in defaults at 1 kHz). Each communication step is one
//! plant step (h = dt_s); the inputs follow a small sine on every surface.

use std::ffi::CString;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use aeroplant::cli::export::assemble_artifact;
use aeroplant::cli::model_args::ModelArgs;
use aeroplant::cli::simulate::{build_plant, SimOptions};
use aeroplant::fmu::{variables, FmuSetup, VarKind, MODEL_FILE, SETUP_FILE};
use aeroplant_fmu::*;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = std::env::temp_dir().join(format!("aeroplant-bench-fmu-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = match args.first().filter(|a| !a.starts_with("--")) {
        Some(m) => PathBuf::from(m),
        None => {
            // The bundled male-uav case, aeroelastic with 6 elastic modes (the daemon's default).
            let case = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config/cases/male-uav");
            let a = ModelArgs { scenario: Some("aeroelastic".into()), elastic: Some("6".into()), ..Default::default() };
            let (art, _) = assemble_artifact(&case, &a).unwrap_or_else(|e| {
                eprintln!("error: {e:#}");
                std::process::exit(2)
            });
            let p = dir.join("male-uav-aeroelastic-6.json");
            art.write(&p).unwrap();
            p
        }
    };
    let steps: u64 = args
        .iter()
        .position(|a| a == "--steps")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(200_000);
    let opts =
        SimOptions { config: None, rate_hz: None, allow_unstable: false, gusts: &[], turbulence: None, schedule: None };
    let (art, _cfg, mut plant) = build_plant(&model, &opts).unwrap_or_else(|e| {
        eprintln!("error: {e:#}");
        std::process::exit(2)
    });
    let setup = FmuSetup::from_plant(&art, &plant);
    if model != dir.join(MODEL_FILE) {
        std::fs::copy(&model, dir.join(MODEL_FILE)).unwrap();
    }
    std::fs::write(dir.join(SETUP_FILE), setup.to_json()).unwrap();

    let vars = variables(&plant, &setup);
    let in_vr: Vec<u32> =
        (0..vars.len() as u32).filter(|&k| matches!(vars[k as usize].kind, VarKind::Input(_))).collect();
    let out_vr: Vec<u32> =
        (0..vars.len() as u32).filter(|&k| matches!(vars[k as usize].kind, VarKind::Output(_))).collect();
    let trim = plant.trim_command().to_vec();
    let inputs: Vec<Vec<f64>> =
        (0..1000).map(|k| trim.iter().map(|t| t + 0.01 * (k as f64 * 0.0063).sin()).collect()).collect();
    let dt = plant.dt_s();

    // The plant's own step.
    let mut y = vec![0.0; plant.n_outputs()];
    let t0 = Instant::now();
    for k in 0..steps {
        black_box(plant.step(&inputs[(k % 1000) as usize], &mut y));
    }
    let plant_ns = t0.elapsed().as_nanos() as f64 / steps as f64;

    let cb = Fmi2CallbackFunctions {
        // No logger: a C-variadic callback cannot be defined in stable Rust (the FMU logs only on errors).
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    };
    let name = CString::new("bench").unwrap();
    let guid = CString::new(setup.guid()).unwrap();
    let res = CString::new(format!("file://{}", dir.display())).unwrap();
    let run = |with_io: bool| -> f64 {
        unsafe {
            let c = fmi2Instantiate(name.as_ptr(), 1, guid.as_ptr(), res.as_ptr(), &cb, 0, 0);
            assert!(!c.is_null(), "fmi2Instantiate failed");
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), FMI2_OK);
            assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
            assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK);
            let mut yo = vec![0.0; out_vr.len()];
            let t0 = Instant::now();
            for k in 0..steps {
                if with_io {
                    let u = &inputs[(k % 1000) as usize];
                    fmi2SetReal(c, in_vr.as_ptr(), in_vr.len(), u.as_ptr());
                }
                let s = fmi2DoStep(c, k as f64 * dt, dt, 1);
                if with_io {
                    fmi2GetReal(c, out_vr.as_ptr(), out_vr.len(), yo.as_mut_ptr());
                }
                black_box((s, &yo));
            }
            let ns = t0.elapsed().as_nanos() as f64 / steps as f64;
            fmi2Terminate(c);
            fmi2FreeInstance(c);
            ns
        }
    };
    let do_step_ns = run(false);
    let full_ns = run(true);
    let _ = std::fs::remove_dir_all(&dir);

    println!("# aeroplant bench_fmu");
    println!("\nmachine: {}", aeroplant::bench_util::machine());
    println!("build: {}", if cfg!(debug_assertions) { "debug" } else { "release" });
    println!(
        "model: {} ({} states, {} inputs, {} outputs, dt {} s), {steps} steps each\n",
        model.display(),
        plant.n_states(),
        plant.n_inputs(),
        plant.n_outputs(),
        dt
    );
    println!("| path | ns per step |");
    println!("|---|---:|");
    println!("| DiscretePlant::step | {plant_ns:.0} |");
    println!("| fmi2DoStep (h = dt) | {do_step_ns:.0} |");
    println!("| fmi2SetReal (inputs) + fmi2DoStep + fmi2GetReal (all outputs) | {full_ns:.0} |");
}
