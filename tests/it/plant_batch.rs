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
                batch.state(c).iter().zip(p.state()).all(|(a, b)| a.to_bits() == b.to_bits()),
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
        // K across the kernel's column groups (1, a partial group, several groups + a tail)
        for k in [1, 3, 9] {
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
