//! The disturbance aggregate the plant steps: an optional turbulence generator plus up to
//! [`GUST_CAPACITY`] scheduled 1 − cos gusts in a fixed array (no allocation when scheduling or
//! stepping), summed into one gust velocity per plant step.
//!
//! # A moving flight condition
//! A discrete gust is a profile in the distance x flown into it (the frozen field). At constant
//! airspeed x = V (t − t0); when the airspeed changes ([`Disturbances::set_airspeed`]) each gust
//! keeps an anchor (t_a, x_a) with x = x_a + V (t − t_a), moved to the change, so x stays the
//! distance flown (exact for an airspeed constant over each step) and the gust is met over its
//! length 2H whatever the speed history. Turbulence follows through
//! [`Disturbances::adopt_turbulence`] (new filters, the same field and noise streams).

use super::{positive, DisturbanceError, GustVelocity, OneMinusCosine, Turbulence};

/// Most discrete gusts that can be scheduled at once.
pub const GUST_CAPACITY: usize = 8;

/// Turbulence plus scheduled discrete gusts at one airspeed.
#[derive(Debug, Clone)]
pub struct Disturbances {
    airspeed_m_s: f64,
    turbulence: Option<Turbulence>,
    gusts: [Option<Scheduled>; GUST_CAPACITY],
}

/// A scheduled gust and its distance anchor: x = `x_m` + V (t − `t_s`) into the gust.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Scheduled {
    gust: OneMinusCosine,
    t_s: f64,
    x_m: f64,
}

impl Disturbances {
    /// Disturbances for an aircraft at true airspeed `airspeed_m_s`; a turbulence generator, if
    /// given, must have been built for the same airspeed.
    pub fn new(airspeed_m_s: f64, turbulence: Option<Turbulence>) -> Result<Self, DisturbanceError> {
        positive("disturbances", "airspeed_m_s", airspeed_m_s)?;
        if let Some(t) = &turbulence {
            if t.spec().airspeed_m_s != airspeed_m_s {
                return Err(DisturbanceError::AirspeedMismatch { airspeed_m_s, turbulence_m_s: t.spec().airspeed_m_s });
            }
        }
        Ok(Disturbances { airspeed_m_s, turbulence, gusts: [None; GUST_CAPACITY] })
    }

    pub fn airspeed_m_s(&self) -> f64 {
        self.airspeed_m_s
    }

    pub fn turbulence(&self) -> Option<&Turbulence> {
        self.turbulence.as_ref()
    }

    /// The turbulence generator, for [`Turbulence::reset`].
    pub fn turbulence_mut(&mut self) -> Option<&mut Turbulence> {
        self.turbulence.as_mut()
    }

    /// Adds `gust` to the schedule; an error when all [`GUST_CAPACITY`] slots hold gusts that
    /// have not finished yet.
    pub fn schedule_gust(&mut self, gust: OneMinusCosine) -> Result<(), DisturbanceError> {
        match self.gusts.iter_mut().find(|slot| slot.is_none()) {
            Some(slot) => {
                *slot = Some(Scheduled { gust, t_s: gust.start_s(), x_m: 0.0 });
                Ok(())
            }
            None => Err(DisturbanceError::ScheduleFull { capacity: GUST_CAPACITY }),
        }
    }

    /// The scheduled gusts not yet retired.
    pub fn scheduled(&self) -> impl Iterator<Item = &OneMinusCosine> {
        self.gusts.iter().flatten().map(|s| &s.gust)
    }

    /// The airspeed is `airspeed_m_s` from plant time `t_s` on (a moving flight condition): the
    /// gusts' distance anchors move to `t_s` (module doc) and the gust angles are taken at the
    /// new speed. Turbulence is retuned separately ([`Disturbances::adopt_turbulence`]). Nothing
    /// changes when the speed is the same; a non-finite or non-positive speed is ignored.
    /// Allocation-free.
    pub fn set_airspeed(&mut self, t_s: f64, airspeed_m_s: f64) {
        if airspeed_m_s == self.airspeed_m_s || !(airspeed_m_s.is_finite() && airspeed_m_s > 0.0) {
            return;
        }
        for s in self.gusts.iter_mut().flatten() {
            if t_s > s.t_s {
                s.x_m += self.airspeed_m_s * (t_s - s.t_s);
                s.t_s = t_s;
            }
        }
        self.airspeed_m_s = airspeed_m_s;
    }

    /// Continues the turbulence with the filters `f` ([`Turbulence::adopt`]); no-op without
    /// turbulence. Allocation-free.
    pub fn adopt_turbulence(&mut self, f: &super::TurbulenceFilters) {
        if let Some(t) = &mut self.turbulence {
            t.adopt(f);
        }
    }

    /// Takes `other`'s gust schedule (turbulence untouched; see [`Turbulence::reset`]).
    /// Allocation-free.
    pub fn restore_gusts_from(&mut self, other: &Disturbances) {
        self.gusts = other.gusts;
    }

    /// Number of scheduled gusts not yet retired.
    pub fn pending_gusts(&self) -> usize {
        self.gusts.iter().filter(|g| g.is_some()).count()
    }

    /// The total gust at plant time `t_s`: one turbulence step (call once per plant step) plus
    /// every scheduled gust at `t_s`. Gusts the aircraft has left by `t_s` are retired.
    pub fn step(&mut self, t_s: f64) -> GustVelocity {
        let mut total = self.turbulence.as_mut().map(Turbulence::step).unwrap_or_default();
        for slot in &mut self.gusts {
            if let Some(s) = slot {
                let x_m = s.x_m + self.airspeed_m_s * (t_s - s.t_s);
                total = total + s.gust.gust_velocity_at_m(x_m);
                if x_m > 2.0 * s.gust.gradient_m() {
                    *slot = None;
                }
            }
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::disturbance::{GustAxis, PerAxis, TurbulenceModel, TurbulenceSpec};

    fn gust(axis: GustAxis, start_s: f64) -> OneMinusCosine {
        OneMinusCosine::new(axis, 25.0, 4.0, start_s).unwrap()
    }

    #[test]
    fn gusts_sum_and_retire() {
        let mut d = Disturbances::new(50.0, None).unwrap();
        d.schedule_gust(gust(GustAxis::Vertical, 1.0)).unwrap();
        d.schedule_gust(gust(GustAxis::Vertical, 1.0)).unwrap();
        d.schedule_gust(gust(GustAxis::Lateral, 1.5)).unwrap();
        assert_eq!(d.step(0.5), GustVelocity::default());
        // H = 25 m at 50 m/s: the vertical pair peaks at t = 1.5 s, the lateral one starts then.
        let peak = d.step(1.5);
        assert!((peak.w_m_s - 8.0).abs() < 1e-12 && peak.v_m_s.abs() < 1e-12 && peak.u_m_s == 0.0);
        assert_eq!(d.pending_gusts(), 3);
        d.step(2.01);
        assert_eq!(d.pending_gusts(), 1);
        assert!((d.step(2.0).v_m_s - 4.0).abs() < 1e-12);
        d.step(3.0);
        assert_eq!(d.pending_gusts(), 0);
    }

    /// H = 25 m entered at 50 m/s; a quarter second in (x = H/2) the speed halves: the peak is
    /// met at x = H, 0.5 s later, and the gust left at x = 2H, 1.5 s after the change.
    #[test]
    fn a_gust_is_flown_by_distance_when_the_speed_changes() {
        let mut d = Disturbances::new(50.0, None).unwrap();
        d.schedule_gust(gust(GustAxis::Vertical, 1.0)).unwrap();
        assert!((d.step(1.25).w_m_s - 2.0).abs() < 1e-12, "half way up at x = H/2");
        d.set_airspeed(1.25, 25.0);
        assert!((d.step(1.75).w_m_s - 4.0).abs() < 1e-12, "the peak at x = H");
        assert!(d.step(2.74).w_m_s > 0.0);
        assert_eq!(d.pending_gusts(), 1);
        assert_eq!(d.step(2.76).w_m_s, 0.0);
        assert_eq!(d.pending_gusts(), 0, "left at x = 2H");
        // The same speed again changes nothing.
        let mut e = Disturbances::new(50.0, None).unwrap();
        e.schedule_gust(gust(GustAxis::Vertical, 1.0)).unwrap();
        let mut f = e.clone();
        f.set_airspeed(1.1, 50.0);
        assert_eq!(e.step(1.3), f.step(1.3));
    }

    #[test]
    fn a_full_schedule_is_an_error() {
        let mut d = Disturbances::new(50.0, None).unwrap();
        for i in 0..GUST_CAPACITY {
            d.schedule_gust(gust(GustAxis::Vertical, i as f64)).unwrap();
        }
        let e = d.schedule_gust(gust(GustAxis::Vertical, 0.0)).unwrap_err();
        assert_eq!(e.to_string(), "disturbances: gust schedule is full (capacity 8)");
        d.step(100.0);
        assert!(d.schedule_gust(gust(GustAxis::Vertical, 200.0)).is_ok());
    }

    #[test]
    fn turbulence_is_added_and_airspeeds_must_agree() {
        let spec = TurbulenceSpec {
            model: TurbulenceModel::Dryden,
            sigma_m_s: PerAxis::splat(1.0),
            scale_length_m: PerAxis::splat(100.0),
            airspeed_m_s: 60.0,
            seed: 3,
            axes: PerAxis::splat(true),
        };
        let e = Disturbances::new(50.0, Some(Turbulence::new(spec, 0.01).unwrap())).unwrap_err();
        assert_eq!(e.to_string(), "disturbances: airspeed_m_s 50 differs from the turbulence airspeed_m_s 60");
        let mut reference = Turbulence::new(spec, 0.01).unwrap();
        let mut d = Disturbances::new(60.0, Some(Turbulence::new(spec, 0.01).unwrap())).unwrap();
        d.schedule_gust(OneMinusCosine::new(GustAxis::Vertical, 30.0, 5.0, 0.0).unwrap()).unwrap();
        for k in 0..100 {
            let t = k as f64 * 0.01;
            let expected = reference.step().w_m_s
                + OneMinusCosine::new(GustAxis::Vertical, 30.0, 5.0, 0.0).unwrap().velocity_m_s(t, 60.0);
            assert_eq!(d.step(t).w_m_s, expected);
        }
        assert!(Disturbances::new(0.0, None).is_err());
    }
}
