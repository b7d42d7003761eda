//! `BatchPlant`: every run of a batch equals the single `DiscretePlant` stepped with the same
//! inputs, bit for bit (the batched product's column c is the plant kernel's own mat-vec), for
//! every kernel this CPU runs, through saturation, an invalid input and a divergence.

use aeroplant::config::{builtin_with, Overrides};
use aeroplant::plant::batch::BatchPlant;
use aeroplant::plant::kernels::KernelKind;
use aeroplant::plant::synthetic::synthetic_aircraft;
use aeroplant::plant::{DiscretePlant, PlantOptions, StepOutcome};

fn bundled_plant() -> DiscretePlant {
    let (artifact, _) = aeroplant::daemon::bundled_model().unwrap();
    builtin_with(&Overrides::default()).unwrap().build_plant(&artifact.model).unwrap()
}

/// Run c's command at step s: a doublet of its own size (large ones saturate), one NaN.
fn command(trim: &[f64], c: usize, s: usize) -> Vec<f64> {
    let amp = 1e-3 * (c + 1) as f64 * if c % 3 == 2 { 300.0 } else { 1.0 };
    let mut u: Vec<f64> = trim.iter().map(|t| t + if (50..150).contains(&s) { amp } else { -0.3 * amp }).collect();
    if c == 1 && s == 77 {
        u[0] = f64::NAN;
    }
    u
}

fn check_batch_against_singles(plant: &DiscretePlant, k: usize, steps: usize, with_gust: bool) -> [usize; 4] {
    let mut singles: Vec<DiscretePlant> = (0..k).map(|_| plant.clone()).collect();
    let mut batch = BatchPlant::new(plant, k);
    assert_eq!(batch.kernel(), plant.kernel());
    let (nc, ng, ny) = (plant.n_inputs(), plant.gusts().len(), plant.n_outputs());
    let (mut ub, mut gb, mut yb) =
        (vec![0.0; nc * k], vec![0.0; if with_gust { ng * k } else { 0 }], vec![0.0; ny * k]);
    let mut outcomes = vec![StepOutcome::Ok; k];
    let mut ys = vec![0.0; ny];
    let mut seen = [0usize; 4];
    for s in 0..steps {
        for c in 0..k {
            ub[c * nc..(c + 1) * nc].copy_from_slice(&command(plant.trim_command(), c, s));
            if with_gust {
                for q in 0..ng {
                    gb[c * ng + q] = if (20..40).contains(&s) { 0.02 * (c + q + 1) as f64 } else { 0.0 };
                }
            }
        }
        batch.step(&ub, &gb, &mut yb, &mut outcomes);
        for (c, p) in singles.iter_mut().enumerate() {
            let g: &[f64] = if with_gust { &gb[c * ng..(c + 1) * ng] } else { &[] };
            let o = p.step_with_gust(&ub[c * nc..(c + 1) * nc], g, &mut ys);
            assert_eq!(outcomes[c], o, "step {s} run {c}");
            seen[match o {
                StepOutcome::Ok => 0,
                StepOutcome::Saturated => 1,
                StepOutcome::InvalidInput => 2,
                StepOutcome::Diverged => 3,
            }] += 1;
            let yc = &yb[c * ny..(c + 1) * ny];
            assert!(yc.iter().zip(&ys).all(|(a, b)| a.to_bits() == b.to_bits()), "step {s} run {c}: outputs differ");
            assert!(
                batch.state(c).zip(p.state()).all(|(a, b)| a.to_bits() == b.to_bits()),
                "step {s} run {c}: states differ"
            );
            assert_eq!(batch.is_diverged(c), p.is_diverged());
        }
    }
    seen
}

#[test]
fn every_run_of_a_batch_equals_the_single_plant_bit_for_bit() {
    let base = bundled_plant();
    for kind in KernelKind::ALL.into_iter().filter(|k| k.available()) {
        let mut p = base.clone();
        p.set_kernel(kind).unwrap();
        // K across the kernels' run vectors and tiles (AVX-512: 8 and 32, AVX2: 4 and 12): one
        // run, partial vectors, a tile and a tail
        for k in [1, 2, 3, 5, 9, 33] {
            let seen = check_batch_against_singles(&p, k, 300, true);
            assert!(seen[0] > 0, "{kind:?} K = {k}: {seen:?}");
            if k >= 3 {
                // run 1 had a NaN command once, run 2 saturates
                assert!(seen[1] > 0 && seen[2] == 1, "{kind:?} K = {k}: {seen:?}");
            }
        }
    }
}

#[test]
fn a_diverging_run_stops_alone_as_the_single_plant_does() {
    let syn = synthetic_aircraft(4, 3, &["elevator", "aileron", "rudder"], 11);
    let specs = [aeroplant::plant::ActuatorSpec::default(); 3];
    // a small state-norm bound: the larger commands diverge, the small ones do not
    let opts = PlantOptions { dt_s: 1e-3, allow_unstable: true, max_state_norm: 0.05 };
    let p = DiscretePlant::new(&syn.model, &specs, opts).unwrap();
    for kind in KernelKind::ALL.into_iter().filter(|k| k.available()) {
        let mut q = p.clone();
        q.set_kernel(kind).unwrap();
        let seen = check_batch_against_singles(&q, 6, 400, false);
        assert!(seen[3] > 0 && seen[0] > 0, "{kind:?}: {seen:?}");
    }
}

#[test]
fn reloaded_and_parked_slots_step_as_their_own_plants() {
    // 17 states + inputs: the panels (6 and 4 rows) end in a partial one.
    let syn = synthetic_aircraft(2, 1, &["elevator", "aileron", "rudder"], 5);
    let specs = [aeroplant::plant::ActuatorSpec::default(); 3];
    let p = DiscretePlant::new(&syn.model, &specs, PlantOptions::new(1e-3)).unwrap();
    assert_ne!(p.n_states() % 6, 0);
    for kind in KernelKind::ALL.into_iter().filter(|k| k.available()) {
        let mut q = p.clone();
        q.set_kernel(kind).unwrap();
        let k = 5;
        let mut batch = BatchPlant::new(&q, k);
        let mut singles: Vec<Option<DiscretePlant>> = (0..k).map(|_| Some(q.clone())).collect();
        let (nc, ny) = (q.n_inputs(), q.n_outputs());
        let (mut ub, mut yb, mut outcomes) = (vec![0.0; nc * k], vec![0.0; ny * k], vec![StepOutcome::Ok; k]);
        let mut ys = vec![0.0; ny];
        for s in 0..200 {
            // slot 3 parked from step 40 to 90, then given a fresh plant stepped 7 times on its own;
            // the last slot parked from step 120 on (the products then stop one slot short)
            if s == 40 {
                batch.park(3);
                singles[3] = None;
            }
            if s == 90 {
                let mut fresh = q.clone();
                for _ in 0..7 {
                    fresh.step(&command(q.trim_command(), 0, 60), &mut ys);
                }
                batch.load(3, &fresh);
                singles[3] = Some(fresh);
            }
            if s == 120 {
                batch.park(k - 1);
                singles[k - 1] = None;
            }
            for c in 0..k {
                ub[c * nc..(c + 1) * nc].copy_from_slice(&command(q.trim_command(), c, s));
            }
            batch.step(&ub, &[], &mut yb, &mut outcomes);
            for (c, single) in singles.iter_mut().enumerate() {
                let Some(sp) = single else {
                    assert!(batch.is_parked(c));
                    continue;
                };
                let o = sp.step(&ub[c * nc..(c + 1) * nc], &mut ys);
                assert_eq!(outcomes[c], o, "{kind:?} step {s} run {c}");
                assert!(yb[c * ny..(c + 1) * ny].iter().zip(&ys).all(|(a, b)| a.to_bits() == b.to_bits()));
                assert!(batch.state(c).zip(sp.state()).all(|(a, b)| a.to_bits() == b.to_bits()));
            }
        }
    }
}
