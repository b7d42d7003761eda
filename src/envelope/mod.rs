//! The flight envelope of one case: a flight condition other than the case's own
//! ([`point`]), the trim there ([`crate::unified::trim`]), and the model there ([`family`]: the case's fitted
//! model assembled again at that condition, on the same fit).
//!
//! `aeroplant assemble|analyze|flutter --at V=..,altitude=..` and a plant whose flight
//! condition moves while it runs both go through [`family::ModelFamily::at`].

pub mod driver;
pub mod family;
pub mod point;
pub mod schedule;
/// The trim at another condition (it belongs to the model side: [`crate::unified::trim`]).
pub use crate::unified::trim;

pub use driver::{EnvelopeDriver, Move, Update};
pub use family::{AtPoint, MachAero, ModelFamily};
pub use point::{Air, Condition, PointSpec};
pub use schedule::Schedule;
pub use trim::{Trim, TrimLaw};

/// A bad flight condition or a model that cannot be made there; names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvelopeError {
    #[error("{field}: {message}")]
    Field { field: &'static str, message: String },
    #[error("{0}")]
    Mach(String),
    #[error("assembly: {0}")]
    Assembly(String),
    #[error("schedule: {0}")]
    Schedule(String),
}
