//! Modelling benchmarks: RFA fit time on male-uav (Roger 4 lags, minimum-state 8 lag states, and
//! the default physics-chosen fit with its gate-chosen lag count, against the plain Roger fit as
//! the baseline of the same run), assembly + eigen-analysis of all four scenarios, and a
//! 100-point flutter sweep.
//! Prints a table with the machine. Run: `cargo run --release --bin bench_model [-- --only PART]`,
//! PART one of `fits`, `scenarios`, `sweep`, `step` (one part alone, e.g. under `perf record`).
//! Each figure is the minimum over repeats (the machine is shared; minima are the stable part).

use std::path::Path;
use std::time::Instant;

use aeroplant::analysis::{self, flutter};
use aeroplant::io::case::{load, Loaded};
use aeroplant::io::matrices::load_matrices;
use aeroplant::rfa::{self, FitOptions, GafTable, LagRule};
use aeroplant::unified::aeroelastic::{self, AssemblyOptions, ElasticSelection};
use aeroplant::unified::Scenario;

fn min_time<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..reps {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64());
        last = Some(r);
    }
    (best, last.expect("reps > 0"))
}

fn main() {
    let only: Option<String> = {
        let a: Vec<String> = std::env::args().skip(1).collect();
        match a.as_slice() {
            [] => None,
            [f, p] if f == "--only" && ["fits", "scenarios", "sweep", "step"].contains(&p.as_str()) => Some(p.clone()),
            _ => {
                eprintln!("usage: bench_model [--only fits|scenarios|sweep|step]");
                std::process::exit(2);
            }
        }
    };
    let part = |p: &str| only.as_deref().is_none_or(|o| o == p);
    let case_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/cases/male-uav");
    let Loaded { case, matrices } = load(&case_dir).expect("male-uav case");
    let mats = matrices.expect("male-uav has structure and aero tables");
    // The structural and control columns (the gust columns are fitted after them, see below).
    let ncols = case.modes.len() + case.surfaces.len();
    let owned = GafTable {
        k: mats.aero[0].table.k.clone(),
        q: mats.aero[0].table.q.iter().map(|q| q.columns(0, ncols).into_owned()).collect(),
    };
    let table: &GafTable = &owned;
    println!("machine: {}", aeroplant::bench_util::machine());
    println!("build: {}", if cfg!(debug_assertions) { "debug" } else { "release" });
    println!();
    println!("| benchmark | size | time (min of repeats) | note |");
    println!("|---|---|---|---|");
    if part("fits") {
        let (t, (_, rep)) = min_time(5, || rfa::fit(table, &FitOptions::roger(LagRule::Zaero { n: 4 })).expect("fit"));
        let t_roger = t;
        println!(
            "| RFA fit, Roger, 4 lags (ZAERO rule) | 19x23, 14 k | {:.2} ms | max element error {:.3e} |",
            t * 1e3,
            rep.max_error
        );
        let (t, (_, rep)) = min_time(3, || rfa::fit(table, &FitOptions::minimum_state(8)).expect("fit"));
        println!(
        "| RFA fit, minimum-state, 8 lag states | 19x23, 14 k | {:.2} ms | {} iterations, max element error {:.3e} |",
        t * 1e3,
        rep.history.len().saturating_sub(1),
        rep.max_error
    );
        // The default pipeline (what `assemble`, `analyze` and the daemon run): physics-chosen range,
        // weights and optimised lags for 2..6 lags, each gated against p-k on the table.
        for (label, elastic) in [("6 elastic modes (the bundled plant)", "6"), ("13 elastic modes", "13")] {
            let dir = case_dir.clone();
            let spec = aeroplant::spec::ModelOptions {
                scenario: Some("aeroelastic".into()),
                elastic: Some(elastic.into()),
                ..Default::default()
            }
            .validate()
            .expect("spec");
            let l = aeroplant::spec::load(&dir).expect("load");
            let (t, b) = min_time(5, || aeroplant::spec::build(&l, &spec).expect("build"));
            let g = b.gate.as_ref().expect("gate");
            println!(
            "| default fit + gate + assembly, aeroelastic, {label} | {} lag states | {:.0} ms ({:.1}x the Roger 4-lag fit) | root error {:.3} %, response error {:.3} % |",
            b.result.assembled.n_lag,
            t * 1e3,
            t / t_roger,
            100.0 * g.root_error_max,
            100.0 * g.response_error_max
        );
        }
    }
    if part("scenarios") {
        let mut total = 0.0;
        for sc in Scenario::ALL {
            let opts =
                AssemblyOptions { scenario: sc, elastic: ElasticSelection::All, physics: None, ..Default::default() };
            let (t, n) = min_time(3, || {
                let res = aeroelastic::assemble_case(&case, &mats, &opts).expect("assemble");
                let roots = analysis::named_roots(&res.assembled).expect("eig");
                roots.len()
            });
            total += t;
            println!(
                "| fit + assembly + named eigen-analysis, {} | {n} states | {:.2} ms | Roger 4 lags |",
                sc.name(),
                t * 1e3
            );
        }
        println!("| all four scenarios | | {:.2} ms | |", total * 1e3);
    }
    if part("sweep") {
        // 100-point velocity sweep: fit once, then substitute + assemble + eigen per point.
        let opts = AssemblyOptions {
            scenario: Scenario::Aeroelastic,
            elastic: ElasticSelection::All,
            physics: None,
            ..Default::default()
        };
        let prep = aeroelastic::prepare(&case, &mats, &opts).expect("prepare");
        let (t, _) = min_time(2, || {
            for i in 0..100 {
                let mut fc = case.flight.clone();
                fc.v = 30.0 + 120.0 * i as f64 / 99.0;
                let res = aeroelastic::finish(&case, &prep, &fc).expect("finish");
                let _ = analysis::eig(&res.assembled.model.a, "A").expect("eig");
            }
        });
        println!("| 100-point velocity sweep (assembly + eigenvectors per point), aeroelastic 13 modes | 130 states | {:.1} ms | {:.2} ms/point |", t * 1e3, t * 10.0);
        // The floor of any sweep of these points: the eigen-solves alone (balancing + faer's
        // nonsymmetric eigen with vectors, `analysis::eig`), on one core and on every core.
        let mats_a: Vec<_> = (0..100)
            .map(|i| {
                let mut fc = case.flight.clone();
                fc.v = 30.0 + 120.0 * i as f64 / 99.0;
                aeroelastic::finish(&case, &prep, &fc).expect("finish").assembled.model.a
            })
            .collect();
        let eig_all = |threads: usize| {
            min_time(3, || {
                aeroplant::par::map_ordered(
                    mats_a.len(),
                    Some(threads),
                    &|i| analysis::eig(&mats_a[i], "A").is_ok(),
                    &mut || {},
                )
            })
            .0
        };
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let (e1, en) = (eig_all(1), eig_all(cores));
        println!(
            "| eigen-solves alone (balance + eigenvalues and vectors), the same 100 matrices, 1 thread | 130 states | {:.1} ms | {:.2} ms/point |",
            e1 * 1e3,
            e1 * 10.0
        );
        println!(
            "| eigen-solves alone, {cores} threads (the floor of a {cores}-thread sweep) | 130 states | {:.1} ms | {:.2}x the 1-thread solves |",
            en * 1e3,
            e1 / en
        );
        // The same sweep through `flutter::state_space_sweep` (trimmed points, naming, tracking),
        // points solved on one thread and on every core, in this run.
        let kind = flutter::SweepKind::Velocity { rho: case.flight.rho };
        let speeds: Vec<f64> = (0..100).map(|i| 30.0 + 120.0 * i as f64 / 99.0).collect();
        let points = flutter::sweep_points(&kind, &speeds).expect("points");
        let sweep = |threads: usize| {
            let o = flutter::TrackOptions { threads: Some(threads), ..Default::default() };
            min_time(2, || flutter::state_space_sweep(&case, &prep, kind, &points, &o, &mut || {}).expect("sweep"))
        };
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let ((t1, r1), (tn, rn)) = (sweep(1), sweep(cores));
        assert_eq!(
            format!("{:?}", r1.crossings),
            format!("{:?}", rn.crossings),
            "the same crossings on any thread count"
        );
        println!(
            "| flutter::state_space_sweep, 100 points, 1 thread | 130 states | {:.1} ms | {:.2} ms/point |",
            t1 * 1e3,
            t1 * 10.0
        );
        println!(
        "| flutter::state_space_sweep, 100 points, {cores} threads | 130 states | {:.1} ms | {:.2}x the 1-thread sweep |",
        tn * 1e3,
        t1 / tn
    );
    }
    if part("step") {
        step_cost(&case_dir);
    }
}

/// Plant step cost (aeroelastic, 6 elastic modes, 1 kHz): without gust inputs and sensors (the
/// baseline of this run), with the four sensors, and with gusts + sensors flying through Dryden
/// and von Kármán turbulence (the gust input sampled every step; the von Kármán filters have 9–10
/// states per axis against Dryden's 1–2). Minimum over 5 repeats of 20 000 steps.
fn step_cost(case_dir: &Path) {
    use aeroplant::plant::{DiscretePlant, GustInput};
    let spec = aeroplant::spec::ModelOptions {
        scenario: Some("aeroelastic".into()),
        elastic: Some("6".into()),
        ..Default::default()
    }
    .validate()
    .expect("spec");
    let mut base = aeroplant::spec::load(case_dir).expect("load");
    let full = aeroplant::spec::build(&base, &spec).expect("build").result.assembled.model;
    base.case.sensors.clear();
    if let Some(a) = &mut base.case.aero {
        a.gust = None;
        for s in &mut a.sets {
            s.qhg_names.clear();
        }
    }
    base.matrices = Some(load_matrices(&base.case).expect("matrices"));
    let plain = aeroplant::spec::build(&base, &spec).expect("build").result.assembled.model;
    let dt = 1e-3;
    // The built-in spec at 1/dt (the `simulate --rate --allow-unstable` override path).
    let spec = aeroplant::config::builtin_with(&aeroplant::config::Overrides {
        rate_hz: Some(1.0 / dt),
        allow_unstable: true,
        ..Default::default()
    })
    .expect("spec");
    let mk = |m: &aeroplant::statespace::ContinuousModel| spec.build_plant(m).expect("plant");
    let steps = 20_000u64;
    let run = |p: &mut DiscretePlant, mut g: Option<&mut GustInput>| {
        let u = p.trim_command().to_vec();
        let mut y = vec![0.0; p.n_outputs()];
        min_time(5, || {
            p.reset_to_trim();
            if let Some(g) = g.as_deref_mut() {
                g.reset();
            }
            for k in 0..steps {
                let outcome = aeroplant::plant::step_through(p, g.as_deref_mut(), k, &u, &mut y);
                assert!(
                    matches!(outcome, aeroplant::plant::StepOutcome::Ok | aeroplant::plant::StepOutcome::Saturated),
                    "step {k}: {outcome:?}"
                );
            }
            y[0]
        })
        .0 / steps as f64
    };
    let mut p0 = mk(&plain);
    let mut p1 = mk(&full);
    let v = full.trim.v_m_s;
    let gust_input = |form: &str| {
        let tspec = aeroplant::disturbance::parse_turbulence_spec(&format!("{form}:level=moderate,alt=300,seed=1"), v)
            .expect("spec");
        let d = aeroplant::disturbance::Disturbances::new(
            v,
            Some(aeroplant::disturbance::Turbulence::new(tspec, dt).expect("turbulence")),
        )
        .expect("disturbances");
        GustInput::new(d, p1.gusts(), dt).expect("gust input")
    };
    let (mut g, mut gk) = (gust_input("dryden"), gust_input("vonkarman"));
    // Interleaved rounds, minimum per variant: the figures of one variant are not taken at a
    // different moment of the shared machine than the others'.
    let (mut t0, mut t1, mut t2, mut t3) = (f64::INFINITY, f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for _ in 0..4 {
        t0 = t0.min(run(&mut p0, None));
        t1 = t1.min(run(&mut p1, None));
        t2 = t2.min(run(&mut p1, Some(&mut g)));
        t3 = t3.min(run(&mut p1, Some(&mut gk)));
    }
    let row = |what: &str, p: &DiscretePlant, t: f64| {
        println!(
            "| plant step, aeroelastic 6 modes, {what} | {} states, {} outputs | {:.2} µs | {:.2}x the plain step |",
            p.n_states(),
            p.n_outputs(),
            t * 1e6,
            t / t0
        );
    };
    row("no gust inputs, no sensors (baseline)", &p0, t0);
    row("4 sensors, gust inputs at rest", &p1, t1);
    row("4 sensors, Dryden turbulence through the gust inputs", &p1, t2);
    row("4 sensors, von Kármán turbulence through the gust inputs", &p1, t3);
}
