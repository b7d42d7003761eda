//! The plant's Foxglove channels: one topic, JSON schema and message layout per kind of data,
//! shared by the MCAP recorder ([`crate::runtime::record`]) and the live bridge
//! (`aeroplant foxglove`), so that a recording and a live run look the same in Foxglove and one
//! layout file (`tools/foxglove/aeroplant.layout.json`) serves both.
//!
//! | topic | schema | fields (besides `epoch`, `step_index`, `sim_time_s`) | recording | live |
//! |---|---|---|---|---|
//! | `/aeroplant/state` | `aeroplant.State` | `u`, `w`, `q`, `theta`, `beta`, `p`, `r`, `phi` (stability axes, perturbation from trim), and the totals `total_V_m_s`, `total_alpha_rad`, `total_theta_rad` (trim of the condition now + perturbation) | every step | every state |
//! | `/aeroplant/modal` | `aeroplant.Modal` | `eta_<i>`, `eta_dot_<i>` (modal coordinates and rates) | every step | every state |
//! | `/aeroplant/surfaces` | `aeroplant.Surfaces` | `delta_<surface>` (actual deflections, rad) | every step | every state |
//! | `/aeroplant/sensors` | `aeroplant.Sensors` | `<sensor>_fx` … `<sensor>_dz` (when the model has sensors) | every step | every state |
//! | `/aeroplant/gust` | `aeroplant.Gust` | `w_gust`, `v_gust` (gust angles, rad; when the model has gust axes) | every step | every state |
//! | `/aeroplant/command` | `aeroplant.Command` | `seq` (0 when not known), `deflections_rad.<surface>` | the command held over each step | each zenoh command seen |
//! | `/aeroplant/flags` | `aeroplant.Flags` | `flags` (bits) and one boolean per flag name | — | every state |
//! | `/aeroplant/status` | `aeroplant.Status` | the protocol's Status | — | each Status |
//! | `/aeroplant/info` | `aeroplant.Info` | the protocol's Info | once, at the start | at 1 Hz |
//!
//! Every channel has message encoding `json` and schema encoding `jsonschema`; the schema
//! describes every field (a number field's `description` is its unit, and the case's mode name
//! for modal outputs), and the channel metadata carries `plant_id` and, for output channels, a
//! JSON object `units`. Output fields keep the protocol's output names (`proto/src/outputs.rs`),
//! so a signal has one name on the wire, in CSV, in MCAP and in Foxglove.
//!
//! Log time is the simulated time in ns, continued across resets ([`Timeline`]), in recordings
//! and live alike: a plot's time axis is the plant's own clock, one timeline per run.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use aeroplant_proto::OutputInfo;
use serde_json::{json, Map, Value};

/// Prefix of every topic.
pub const TOPIC_PREFIX: &str = "/aeroplant";
/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";
/// Schema encoding of every channel.
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// What a channel carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Kind {
    State,
    Modal,
    Surfaces,
    Sensors,
    Gust,
    Command,
    Flags,
    Status,
    Info,
}

impl Kind {
    /// Every kind, in topic-table order.
    pub const ALL: [Kind; 9] = [
        Kind::State,
        Kind::Modal,
        Kind::Surfaces,
        Kind::Sensors,
        Kind::Gust,
        Kind::Command,
        Kind::Flags,
        Kind::Status,
        Kind::Info,
    ];

    /// Last topic segment: `state`, `modal`, …
    pub fn name(self) -> &'static str {
        match self {
            Kind::State => "state",
            Kind::Modal => "modal",
            Kind::Surfaces => "surfaces",
            Kind::Sensors => "sensors",
            Kind::Gust => "gust",
            Kind::Command => "command",
            Kind::Flags => "flags",
            Kind::Status => "status",
            Kind::Info => "info",
        }
    }

    /// `/aeroplant/<name>`.
    pub fn topic(self) -> String {
        format!("{TOPIC_PREFIX}/{}", self.name())
    }

    /// `aeroplant.<Name>`.
    pub fn schema_name(self) -> &'static str {
        match self {
            Kind::State => "aeroplant.State",
            Kind::Modal => "aeroplant.Modal",
            Kind::Surfaces => "aeroplant.Surfaces",
            Kind::Sensors => "aeroplant.Sensors",
            Kind::Gust => "aeroplant.Gust",
            Kind::Command => "aeroplant.Command",
            Kind::Flags => "aeroplant.Flags",
            Kind::Status => "aeroplant.Status",
            Kind::Info => "aeroplant.Info",
        }
    }

    /// Which output channel an output name belongs to (the protocol's naming scheme:
    /// the rigid-body names and totals, `eta_*`, `delta_<surface>`, the gust angles, else a
    /// sensor).
    fn of_output(name: &str, surfaces: &[String]) -> Kind {
        if aeroplant_proto::outputs::RIGID_BODY.iter().any(|(n, _)| *n == name)
            || aeroplant_proto::outputs::TOTALS.iter().any(|(n, _, _)| *n == name)
        {
            Kind::State
        } else if name.starts_with("eta_") {
            Kind::Modal
        } else if name.strip_prefix("delta_").is_some_and(|s| surfaces.iter().any(|x| x == s)) {
            Kind::Surfaces
        } else if name == "w_gust" || name == "v_gust" {
            Kind::Gust
        } else {
            Kind::Sensors
        }
    }
}

/// A channel's description (what a sink advertises or an MCAP file declares).
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelSpec {
    pub kind: Kind,
    pub topic: String,
    pub schema_name: &'static str,
    /// JSON Schema text.
    pub schema: String,
    pub metadata: BTreeMap<String, String>,
}

/// One output channel: which outputs (indices into the output vector) it carries.
#[derive(Debug, Clone, PartialEq)]
struct OutputChannel {
    spec: ChannelSpec,
    indices: Vec<usize>,
    /// Pre-escaped `"name":`.
    keys: Vec<String>,
}

/// The channels of one plant (its surfaces and outputs) and their message writers.
#[derive(Debug, Clone, PartialEq)]
pub struct Channels {
    plant_id: String,
    outputs: Vec<OutputChannel>,
    command: ChannelSpec,
    command_keys: Vec<String>,
    flags: ChannelSpec,
}

fn json_str(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"?\"".into())
}

/// Shortest round-trip float text (bit-exact through JSON); non-finite as `null`.
fn push_f64(s: &mut String, v: f64) {
    if v.is_finite() {
        let _ = write!(s, "{v:?}");
    } else {
        s.push_str("null");
    }
}

fn header_properties() -> Map<String, Value> {
    let mut p = Map::new();
    p.insert(
        "epoch".into(),
        json!({"type": "integer", "description": "resets since the start of the run (recordings) or of the plant (live)"}),
    );
    p.insert("step_index".into(), json!({"type": "integer", "description": "steps since the last reset"}));
    p.insert("sim_time_s".into(), json!({"type": "number", "description": "s, since the last reset"}));
    p
}

fn object_schema(kind: Kind, properties: Map<String, Value>) -> String {
    json!({"title": kind.schema_name(), "type": "object", "properties": properties}).to_string()
}

/// A JSON Schema describing `example`'s shape (types of every field, recursively): the
/// schema of the `Status` and `Info` channels, made from a value of the protocol type so it
/// cannot drift from it.
pub fn schema_of(example: &Value) -> Value {
    match example {
        Value::Null => json!({}),
        Value::Bool(_) => json!({"type": "boolean"}),
        Value::Number(n) if n.is_f64() => json!({"type": "number"}),
        Value::Number(_) => json!({"type": "integer"}),
        Value::String(_) => json!({"type": "string"}),
        Value::Array(a) => match a.first() {
            Some(v) => json!({"type": "array", "items": schema_of(v)}),
            None => json!({"type": "array"}),
        },
        Value::Object(o) => {
            let props: Map<String, Value> = o.iter().map(|(k, v)| (k.clone(), schema_of(v))).collect();
            json!({"type": "object", "properties": props})
        }
    }
}

/// The spec of a JSON document channel (`Status`, `Info`) with the schema of `example`.
pub fn document_spec(kind: Kind, plant_id: &str, example: &Value) -> ChannelSpec {
    let mut schema = schema_of(example);
    if let Value::Object(o) = &mut schema {
        o.insert("title".into(), Value::String(kind.schema_name().into()));
    }
    ChannelSpec {
        kind,
        topic: kind.topic(),
        schema_name: kind.schema_name(),
        schema: schema.to_string(),
        metadata: BTreeMap::from([("plant_id".to_string(), plant_id.to_string())]),
    }
}

impl Channels {
    /// The channels of a plant with these surfaces and outputs (in the plant's output order).
    /// Output channels with no outputs (no sensors, no gust axes) are left out.
    pub fn new(plant_id: &str, surfaces: &[String], outputs: &[OutputInfo]) -> Self {
        let mut by_kind: BTreeMap<Kind, Vec<usize>> = BTreeMap::new();
        for (i, o) in outputs.iter().enumerate() {
            by_kind.entry(Kind::of_output(&o.name, surfaces)).or_default().push(i);
        }
        let base_meta = BTreeMap::from([("plant_id".to_string(), plant_id.to_string())]);
        let outputs_ch = by_kind
            .into_iter()
            .map(|(kind, indices)| {
                let mut props = header_properties();
                let mut units = Map::new();
                for &i in &indices {
                    let o = &outputs[i];
                    let description = match &o.label {
                        Some(l) => format!("{}, {l}", o.unit),
                        None => o.unit.clone(),
                    };
                    props.insert(o.name.clone(), json!({"type": "number", "description": description}));
                    units.insert(o.name.clone(), Value::String(o.unit.clone()));
                }
                let mut metadata = base_meta.clone();
                metadata.insert("units".into(), Value::Object(units).to_string());
                OutputChannel {
                    spec: ChannelSpec {
                        kind,
                        topic: kind.topic(),
                        schema_name: kind.schema_name(),
                        schema: object_schema(kind, props),
                        metadata,
                    },
                    keys: indices.iter().map(|&i| format!("{}:", json_str(&outputs[i].name))).collect(),
                    indices,
                }
            })
            .collect();
        let mut cmd_props = header_properties();
        cmd_props.insert(
            "seq".into(),
            json!({"type": "integer", "description": "the command's seq (0 when not known, e.g. in recordings)"}),
        );
        let defl: Map<String, Value> = surfaces
            .iter()
            .map(|s| (s.clone(), json!({"type": "number", "description": "rad, commanded absolute deflection"})))
            .collect();
        cmd_props.insert("deflections_rad".into(), json!({"type": "object", "properties": defl}));
        let mut flag_props = header_properties();
        flag_props.insert("flags".into(), json!({"type": "integer", "description": "bit set (proto flags)"}));
        for (_, name) in aeroplant_proto::flags::NAMES {
            flag_props.insert(name.into(), json!({"type": "boolean"}));
        }
        Self {
            plant_id: plant_id.to_string(),
            outputs: outputs_ch,
            command: ChannelSpec {
                kind: Kind::Command,
                topic: Kind::Command.topic(),
                schema_name: Kind::Command.schema_name(),
                schema: object_schema(Kind::Command, cmd_props),
                metadata: base_meta.clone(),
            },
            command_keys: surfaces.iter().map(|s| format!("{}:", json_str(s))).collect(),
            flags: ChannelSpec {
                kind: Kind::Flags,
                topic: Kind::Flags.topic(),
                schema_name: Kind::Flags.schema_name(),
                schema: object_schema(Kind::Flags, flag_props),
                metadata: base_meta,
            },
        }
    }

    /// The plant id the channels were made for.
    pub fn plant_id(&self) -> &str {
        &self.plant_id
    }

    /// The output channels (state, modal, surfaces, sensors, gust: those the model has).
    pub fn output_specs(&self) -> impl Iterator<Item = &ChannelSpec> {
        self.outputs.iter().map(|c| &c.spec)
    }

    /// The command channel.
    pub fn command_spec(&self) -> &ChannelSpec {
        &self.command
    }

    /// The flags channel.
    pub fn flags_spec(&self) -> &ChannelSpec {
        &self.flags
    }

    fn header(out: &mut String, epoch: u32, step_index: u64, sim_time_ns: u64) {
        let _ = write!(out, "{{\"epoch\":{epoch},\"step_index\":{step_index},\"sim_time_s\":");
        push_f64(out, sim_time_ns as f64 * 1e-9);
    }

    /// Writes the message of output channel `k` (index into [`output_specs`](Self::output_specs))
    /// for outputs `y` into `out` (cleared first).
    pub fn output_message(&self, k: usize, epoch: u32, step_index: u64, sim_time_ns: u64, y: &[f64], out: &mut String) {
        out.clear();
        let ch = &self.outputs[k];
        Self::header(out, epoch, step_index, sim_time_ns);
        for (key, &i) in ch.keys.iter().zip(&ch.indices) {
            out.push(',');
            out.push_str(key);
            push_f64(out, y.get(i).copied().unwrap_or(f64::NAN));
        }
        out.push('}');
    }

    /// Writes a command message (deflections in surface order) into `out` (cleared first).
    pub fn command_message(
        &self,
        epoch: u32,
        step_index: u64,
        sim_time_ns: u64,
        seq: u64,
        cmd: &[f64],
        out: &mut String,
    ) {
        out.clear();
        Self::header(out, epoch, step_index, sim_time_ns);
        let _ = write!(out, ",\"seq\":{seq},\"deflections_rad\":{{");
        for (i, (key, &v)) in self.command_keys.iter().zip(cmd).enumerate() {
            if i > 0 {
                out.push(',');
            }
            out.push_str(key);
            push_f64(out, v);
        }
        out.push_str("}}");
    }

    /// Writes a flags message into `out` (cleared first).
    pub fn flags_message(epoch: u32, step_index: u64, sim_time_ns: u64, flags: u32, out: &mut String) {
        out.clear();
        Self::header(out, epoch, step_index, sim_time_ns);
        let _ = write!(out, ",\"flags\":{flags}");
        for (bit, name) in aeroplant_proto::flags::NAMES {
            let _ = write!(out, ",\"{name}\":{}", flags & bit != 0);
        }
        out.push('}');
    }
}

/// Log times: simulated time continued across resets, so one run is one monotonic timeline.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Timeline {
    base_ns: u64,
    last_ns: u64,
}

impl Timeline {
    /// The log time of a message at `sim_time_ns` (since the last reset); `new_epoch` when a
    /// reset happened since the previous call.
    pub fn log_time(&mut self, new_epoch: bool, sim_time_ns: u64) -> u64 {
        if new_epoch {
            self.base_ns = self.last_ns;
        }
        self.last_ns = self.last_ns.max(self.base_ns.saturating_add(sim_time_ns));
        self.last_ns
    }

    /// The latest log time handed out.
    pub fn now(&self) -> u64 {
        self.last_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sig(name: &str, unit: &str) -> OutputInfo {
        OutputInfo { name: name.into(), unit: unit.into(), label: None }
    }

    #[test]
    fn outputs_fall_into_their_channels_and_messages_are_valid_json() {
        let surfaces = vec!["elevator".to_string()];
        let outs = vec![
            sig("u", "m/s"),
            sig("theta", "rad"),
            OutputInfo { name: "eta_1".into(), unit: "1".into(), label: Some("E01".into()) },
            sig("delta_elevator", "rad"),
            sig("imu_fz", "m/s^2"),
            sig("w_gust", "rad"),
        ];
        let ch = Channels::new("p0", &surfaces, &outs);
        let topics: Vec<_> = ch.output_specs().map(|s| s.topic.clone()).collect();
        assert_eq!(
            topics,
            ["/aeroplant/state", "/aeroplant/modal", "/aeroplant/surfaces", "/aeroplant/sensors", "/aeroplant/gust"]
        );
        let y = [1.5, -0.25, 0.1, 0.02, 9.0, 0.001];
        let mut s = String::new();
        let mut got = Map::new();
        for k in 0..topics.len() {
            ch.output_message(k, 2, 7, 7_000_000, &y, &mut s);
            let v: Value = serde_json::from_str(&s).expect("json");
            assert_eq!(v["epoch"], 2);
            assert_eq!(v["step_index"], 7);
            for (key, val) in v.as_object().unwrap() {
                got.insert(key.clone(), val.clone());
            }
            // Every field of the message is in the schema.
            let schema: Value = serde_json::from_str(&ch.output_specs().nth(k).unwrap().schema).unwrap();
            for key in v.as_object().unwrap().keys() {
                assert!(schema["properties"].get(key).is_some(), "{key} not in schema");
            }
        }
        for (o, &v) in outs.iter().zip(&y) {
            assert_eq!(got[&o.name].as_f64(), Some(v), "{}", o.name);
        }
        ch.command_message(0, 3, 3_000_000, 9, &[0.05], &mut s);
        let v: Value = serde_json::from_str(&s).unwrap();
        assert_eq!(v["deflections_rad"]["elevator"].as_f64(), Some(0.05));
        Channels::flags_message(0, 3, 0, aeroplant_proto::flags::PAUSED, &mut s);
        let v: Value = serde_json::from_str(&s).unwrap();
        assert_eq!(v["paused"], true);
        assert_eq!(v["diverged"], false);
    }

    #[test]
    fn timeline_continues_across_resets() {
        let mut t = Timeline::default();
        assert_eq!(t.log_time(false, 0), 0);
        assert_eq!(t.log_time(false, 5), 5);
        assert_eq!(t.log_time(true, 0), 5);
        assert_eq!(t.log_time(false, 3), 8);
    }

    #[test]
    fn schema_of_types_every_field() {
        let s = schema_of(&json!({"a": 1, "b": 1.5, "c": {"d": true}, "e": ["x"]}));
        assert_eq!(s["properties"]["a"]["type"], "integer");
        assert_eq!(s["properties"]["b"]["type"], "number");
        assert_eq!(s["properties"]["c"]["properties"]["d"]["type"], "boolean");
        assert_eq!(s["properties"]["e"]["items"]["type"], "string");
    }
}
