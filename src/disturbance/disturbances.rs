//! The disturbance aggregate the plant steps: an optional turbulence generator plus up to
//! [`GUST_CAPACITY`] scheduled 1 − cos gusts in a fixed array (no allocation when scheduling or
//! stepping), summed into one gust velocity per plant step.

use super::{positive, DisturbanceError, GustVelocity, OneMinusCosine, Turbulence};

/// Most discrete gusts that can be scheduled at once.
pub const GUST_CAPACITY: usize = 8;

/// Turbulence plus scheduled discrete gusts at one airspeed.
#[derive(Debug, Clone)]
pub struct Disturbances {
    airspeed_m_s: f64,
    turbulence: Option<Turbulence>,
    gusts: [Option<OneMinusCosine>; GUST_CAPACITY],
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
                *slot = Some(gust);
                Ok(())
            }
            None => Err(DisturbanceError::ScheduleFull { capacity: GUST_CAPACITY }),
        }
    }

    /// The scheduled gusts not yet retired.
    pub fn scheduled(&self) -> impl Iterator<Item = &OneMinusCosine> {
        self.gusts.iter().flatten()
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
            if let Some(gust) = slot {
                total = total + gust.gust_velocity(t_s, self.airspeed_m_s);
                if t_s > gust.end_s(self.airspeed_m_s) {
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
