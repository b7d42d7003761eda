//! The Control path: protocol requests ([`aeroplant_proto::Control`] JSON, from the zenoh
//! queryable or the iceoryx2 request-response service) → runtime [`ControlRequest`]s → replies.
//!
//! Owns the protocol semantics the runtime does not have itself:
//!
//! * `set_initial_condition` stores the (name, value) pairs (names checked against `Info.outputs`,
//!   values finite and, for `delta_<surface>`, within the surface's limits); nothing is sent to
//!   the runtime.
//! * `reset` = the runtime's `ResetToTrim` (step index back to 0, a new epoch) followed by one
//!   `SetInitialCondition` per stored pair, queued together so they take effect in the same
//!   tick.
//! * `step` = the runtime's `Step` (refused there outside lockstep unless paused).
//!
//! * A flood is refused before it reaches the runtime: a token bucket of
//!   [`CONTROL_BURST`] requests refilled at [`CONTROL_RATE_HZ`] per second admits requests;
//!   beyond it the reply is `{"ok":false,"reason":"rate limited: ..."}`, counted in
//!   `control_refused` and `control_rate_limited`. A refusal costs microseconds and takes no
//!   runtime slot, so a flood cannot starve the real-time thread or queue up behind it.
//!
//! [`ControlBroker`] (any thread, serialised by a mutex) talks to [`ControlPort`] (the runtime's
//! [`ControlSource`], on the real-time thread) through two wait-free SPSC rings. The broker waits
//! for the replies at most [`ControlBroker::timeout`]; a paused runtime still answers (controls are
//! processed while paused), a stopped one yields `{"ok":false,"reason":"... did not answer ..."}`.

use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use aeroplant_proto::{decode_json, Control, ControlReply as PReply};
use rtrb::{Consumer, Producer, RingBuffer};

use super::Wire;
use crate::runtime::{ControlOp, ControlReply, ControlRequest, ControlSource, FixedStr};

const RING: usize = 64;

pub use crate::defaults::{CONTROL_BURST, CONTROL_RATE_HZ};

/// Token bucket of the control path (see the module docs).
struct Bucket {
    tokens: f64,
    last: Instant,
}

impl Bucket {
    fn full() -> Self {
        Self { tokens: CONTROL_BURST, last: Instant::now() }
    }

    /// Takes one token if there is one (refilling for the time since the last call).
    fn take(&mut self) -> bool {
        let now = Instant::now();
        let refill = now.saturating_duration_since(self.last).as_secs_f64() * CONTROL_RATE_HZ;
        self.tokens = (self.tokens + refill).min(CONTROL_BURST);
        self.last = now;
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

struct BrokerInner {
    tx: Producer<ControlRequest>,
    rx: Consumer<ControlReply>,
    next_id: u64,
    /// Initial condition for the next reset: (internal name, value).
    ic: Vec<(String, f64)>,
}

/// Protocol side of the control path (thread-safe; one request at a time).
pub struct ControlBroker {
    inner: Mutex<BrokerInner>,
    bucket: Mutex<Bucket>,
    wire: Arc<Wire>,
    /// Longest wait for the runtime's replies.
    pub timeout: Duration,
}

/// Runtime side of the control path: the [`ControlSource`] handed to `Runtime::run`.
pub struct ControlPort {
    rx: Consumer<ControlRequest>,
    tx: Producer<ControlReply>,
}

/// A broker / port pair for `wire`.
pub fn channel(wire: Arc<Wire>, timeout: Duration) -> (Arc<ControlBroker>, ControlPort) {
    let (qtx, qrx) = RingBuffer::new(RING);
    let (rtx, rrx) = RingBuffer::new(RING);
    let broker = ControlBroker {
        inner: Mutex::new(BrokerInner { tx: qtx, rx: rrx, next_id: 1, ic: Vec::new() }),
        bucket: Mutex::new(Bucket::full()),
        wire,
        timeout,
    };
    (Arc::new(broker), ControlPort { rx: qrx, tx: rtx })
}

impl ControlSource for ControlPort {
    fn poll_request(&mut self) -> Option<ControlRequest> {
        self.rx.pop().ok()
    }

    fn reply(&mut self, r: &ControlReply) {
        let _ = self.tx.push(*r);
    }
}

impl ControlBroker {
    fn count(&self, r: &PReply) {
        let c = &self.wire.counters;
        if r.ok {
            c.control_ok.fetch_add(1, Ordering::Relaxed);
        } else {
            c.control_refused.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// A refusal that never reached the runtime (counted).
    pub fn refuse(&self, reason: &str) -> PReply {
        let r = PReply::refused(reason);
        self.count(&r);
        r
    }

    /// False (and counted) when the request exceeds the rate limit.
    fn admit(&self) -> bool {
        let ok = match self.bucket.lock() {
            Ok(mut b) => b.take(),
            Err(p) => p.into_inner().take(),
        };
        if !ok {
            self.wire.counters.control_rate_limited.fetch_add(1, Ordering::Relaxed);
        }
        ok
    }

    fn rate_limited(&self) -> PReply {
        self.refuse(&format!(
            "rate limited: more than {CONTROL_BURST} control requests in a burst or {CONTROL_RATE_HZ}/s sustained; \
             retry later"
        ))
    }

    /// Decodes and carries out one Control JSON payload. Never fails: a bad payload is a refusal.
    pub fn handle_json(&self, payload: &[u8]) -> PReply {
        if !self.admit() {
            return self.rate_limited();
        }
        let r = match decode_json::<Control>(payload) {
            Ok(c) => return self.handle_admitted(&c),
            Err(e) => PReply::refused(format!("{e}")),
        };
        self.count(&r);
        r
    }

    /// Carries out one Control request (rate limited like [`handle_json`](Self::handle_json)).
    pub fn handle(&self, c: &Control) -> PReply {
        if !self.admit() {
            return self.rate_limited();
        }
        self.handle_admitted(c)
    }

    fn handle_admitted(&self, c: &Control) -> PReply {
        let r = self.handle_inner(c);
        self.count(&r);
        r
    }

    fn handle_inner(&self, c: &Control) -> PReply {
        let mut g = match self.inner.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        match c {
            Control::Pause => self.submit(&mut g, &[ControlOp::Pause], "pause"),
            Control::Resume => self.submit(&mut g, &[ControlOp::Resume], "resume"),
            Control::Reset => {
                let mut ops = vec![ControlOp::ResetToTrim];
                ops.extend(
                    g.ic.iter().map(|(n, v)| ControlOp::SetInitialCondition { name: FixedStr::from_str(n), value: *v }),
                );
                self.submit(&mut g, &ops, "reset")
            }
            Control::SetInitialCondition { values } => match self.check_ic(values) {
                Ok(ic) => {
                    g.ic = ic;
                    PReply::ok()
                }
                Err(why) => PReply::refused(why),
            },
            Control::Step { steps } => self.submit(&mut g, &[ControlOp::Step { steps: *steps }], "step"),
            Control::Gust { axis, gradient_m, amplitude_m_s, t0_s } => {
                let Some(axis) = crate::disturbance::GustAxis::from_direction(axis) else {
                    return PReply::refused(format!("gust: axis must be \"vertical\" or \"lateral\", got '{axis}'"));
                };
                if !(gradient_m.is_finite() && amplitude_m_s.is_finite() && t0_s.is_none_or(|t| t.is_finite())) {
                    return PReply::refused("gust: gradient_m, amplitude_m_s and t0_s must be finite");
                }
                let op =
                    ControlOp::StartGust { axis, gradient_m: *gradient_m, amplitude_m_s: *amplitude_m_s, t0_s: *t0_s };
                self.submit(&mut g, &[op], "gust")
            }
            Control::SetFlightCondition {
                v_m_s,
                altitude_m,
                rho_kg_m3,
                rate_v_m_s2,
                rate_altitude_m_s,
                rate_rho_rel_s,
            } => {
                let op = ControlOp::SetFlightCondition {
                    v_m_s: *v_m_s,
                    altitude_m: *altitude_m,
                    rho_kg_m3: *rho_kg_m3,
                    rate_v_m_s2: *rate_v_m_s2,
                    rate_altitude_m_s: *rate_altitude_m_s,
                    rate_rho_rel_s: *rate_rho_rel_s,
                };
                self.submit(&mut g, &[op], "set_flight_condition")
            }
        }
    }

    /// The output `name` stands for: an output name of Info, or the label of a modal output
    /// (the case's mode name, e.g. `E01` for `eta_1`).
    fn output_name<'a>(&'a self, name: &str) -> Option<&'a str> {
        let outs = &self.wire.info.outputs;
        outs.iter()
            .find(|o| o.name == name)
            .or_else(|| outs.iter().find(|o| o.label.as_deref() == Some(name)))
            .map(|o| o.name.as_str())
    }

    fn check_ic(&self, values: &[(String, f64)]) -> Result<Vec<(String, f64)>, String> {
        let info = &self.wire.info;
        let mut out = Vec::with_capacity(values.len());
        for (name, v) in values {
            let Some(internal) = self.output_name(name) else {
                let names: Vec<&str> = info.outputs.iter().map(|o| o.name.as_str()).collect();
                return Err(format!(
                    "set_initial_condition: unknown output name '{name}' (outputs: {})",
                    names.join(", ")
                ));
            };
            if !v.is_finite() {
                return Err(format!("set_initial_condition: '{name}' = {v} is not finite"));
            }
            if let Some(s) = name.strip_prefix("delta_").and_then(|s| info.surfaces.iter().find(|x| x.name == s)) {
                if *v < s.min_rad || *v > s.max_rad {
                    return Err(format!(
                        "set_initial_condition: '{name}' = {v} outside the surface limits [{}, {}]",
                        s.min_rad, s.max_rad
                    ));
                }
            }
            if internal.len() > 64 {
                return Err(format!("set_initial_condition: output name '{name}' is too long"));
            }
            out.push((internal.to_string(), *v));
        }
        Ok(out)
    }

    fn submit(&self, g: &mut BrokerInner, ops: &[ControlOp], what: &str) -> PReply {
        // Replies to earlier requests that timed out are of no interest any more.
        while g.rx.pop().is_ok() {}
        if g.tx.slots() < ops.len() {
            return PReply::refused(format!("{what}: the runtime's control queue is full"));
        }
        let first = g.next_id;
        for op in ops {
            let id = g.next_id;
            g.next_id += 1;
            let _ = g.tx.push(ControlRequest { id, op: *op });
        }
        self.wire.doorbell.ring();
        let last = g.next_id - 1;
        let deadline = Instant::now() + self.timeout;
        let mut got = 0usize;
        let mut refusal: Option<String> = None;
        while got < ops.len() {
            match g.rx.pop() {
                Ok(r) if (first..=last).contains(&r.id) => {
                    got += 1;
                    if !r.accepted && refusal.is_none() {
                        refusal = Some(r.reason.as_str().to_string());
                    }
                }
                Ok(_) => {}
                Err(_) => {
                    if Instant::now() >= deadline {
                        return PReply::refused(format!(
                            "{what}: the plant runtime did not answer within {} ms (stopped or stalled)",
                            self.timeout.as_millis()
                        ));
                    }
                    std::thread::sleep(Duration::from_micros(100));
                }
            }
        }
        match refusal {
            None => PReply::ok(),
            Some(r) if what == "reset" => PReply::refused(format!("reset done, but the initial condition failed: {r}")),
            Some(r) => PReply::refused(r),
        }
    }
}
