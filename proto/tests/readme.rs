//! `proto/README.md` is the protocol for non-Rust clients: its tables, examples, flag bits,
//! counter list, mode names and version must be the code's. These tests read the document and
//! compare it with what the crate writes:
//!
//! * the JSON field tables of §4 (Status, Info, Control, ControlReply) against the key paths of
//!   serialised values with every optional field populated (`counters.rejected_stale`,
//!   `unstable_modes[].name`, ...): every key the code writes is documented, every documented
//!   field is written, in the documented order and of the documented type; a field the code may
//!   leave out is marked optional; the JSON examples decode and re-encode to the same bytes;
//! * the binary tables of §2 and §3 against the codec constants, the message structs and the
//!   sample offsets; the golden byte dumps against their stated lengths and the decoder;
//! * every markdown table is one block (a blank line inside a table ends it, and the rest
//!   renders as a paragraph of bars).
//!
//! Each check is a function returning its findings, so the tests at the end can show that a
//! drifted document is caught.

use std::mem::{offset_of, size_of};

use aeroplant_proto::{
    command_len, decode_command, decode_json, decode_state, encode_json, flags, state_len, Command, CommandSample,
    Control, ControlReply, Counters, FitSummary, Info, JsonMessage, MessageKind, Mode, OutputInfo, State, StateSample,
    Status, SurfaceInfo, Timing, UnstableModeInfo, COMMAND_FIXED_LEN, COMMAND_SAMPLE_SIZE, HEADER_LEN, MAGIC,
    MAX_COMMAND_LEN, MAX_STATE_LEN, MAX_SURFACES, MAX_VALUES, PROTOCOL_VERSION, STATE_FIXED_LEN, STATE_SAMPLE_SIZE,
};
use serde::de::{Deserializer, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};

fn readme() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).expect("proto/README.md")
}

/// The backticked words of `line`.
fn ticked(line: &str) -> Vec<String> {
    line.split('`').skip(1).step_by(2).map(str::to_string).collect()
}

/// The table row of section `heading` whose first cell is `first`.
fn row<'a>(doc: &'a str, heading: &str, first: &str) -> &'a str {
    let start = doc.find(heading).unwrap_or_else(|| panic!("README has no section '{heading}'"));
    doc[start..]
        .lines()
        .find(|l| l.starts_with(&format!("| {first} |")))
        .unwrap_or_else(|| panic!("section '{heading}' has no row '{first}'"))
}

// ---------------------------------------------------------------------------------------------
// Markdown: sections, tables.

/// The lines of `text` with their 1-based numbers, and whether each is inside a fenced block
/// (the fence lines themselves count as inside).
fn lines_with_fences(text: &str) -> Vec<(usize, &str, bool)> {
    let mut fenced = false;
    let mut out = Vec::new();
    for (i, l) in text.lines().enumerate() {
        let fence = l.trim_start().starts_with("```");
        if fence {
            fenced = !fenced;
        }
        out.push((i + 1, l, fenced || fence));
    }
    out
}

/// The text of the section whose heading line starts with `heading` (e.g. `### 4.1 Status`), up
/// to the next heading of the same or a higher level (headings inside fenced blocks do not
/// count).
fn section<'a>(doc: &'a str, heading: &str) -> &'a str {
    let level = heading.chars().take_while(|c| *c == '#').count();
    let mut start = None;
    let mut offset = 0;
    for (_, l, fenced) in lines_with_fences(doc) {
        if !fenced && l.starts_with('#') {
            let lv = l.chars().take_while(|c| *c == '#').count();
            match start {
                None if l.starts_with(heading) => start = Some(offset),
                Some(s) if lv <= level => return &doc[s..offset],
                _ => {}
            }
        }
        offset += l.len() + 1;
    }
    match start {
        Some(s) => &doc[s..],
        None => panic!("README has no section '{heading}'"),
    }
}

/// The cells of a table line (`\|` is a bar inside a cell).
fn cells(line: &str) -> Vec<String> {
    let l = line.trim();
    let l = l.strip_prefix('|').unwrap_or(l);
    let l = l.strip_suffix('|').unwrap_or(l);
    l.replace("\\|", "\u{0}").split('|').map(|c| c.trim().replace('\u{0}', "|")).collect()
}

fn is_separator(line: &str) -> bool {
    cells(line).iter().all(|c| !c.is_empty() && c.chars().all(|ch| ch == '-' || ch == ':'))
}

/// A run of consecutive lines starting with `|` (outside fenced blocks).
struct Block<'a> {
    /// 1-based number of the first line.
    line: usize,
    lines: Vec<&'a str>,
    /// Whether only blank lines separate this block from the previous one.
    after_blank_of_previous: bool,
}

fn blocks(text: &str) -> Vec<Block<'_>> {
    let mut out: Vec<Block> = Vec::new();
    let mut only_blank_since_block = false;
    let mut in_block = false;
    for (n, l, fenced) in lines_with_fences(text) {
        let bar = !fenced && l.trim_start().starts_with('|');
        if bar {
            if in_block {
                out.last_mut().expect("in a block").lines.push(l);
            } else {
                out.push(Block { line: n, lines: vec![l], after_blank_of_previous: only_blank_since_block });
            }
            in_block = true;
            only_blank_since_block = true;
        } else {
            in_block = false;
            if !l.trim().is_empty() {
                only_blank_since_block = false;
            }
        }
    }
    out
}

/// Findings: tables split by a blank line (a `|...|` line, a blank line, then `|...|` lines with
/// the same number of columns and no header of their own), and bar lines that are no table.
fn table_problems(text: &str) -> Vec<String> {
    let bl = blocks(text);
    let mut out = Vec::new();
    for (i, b) in bl.iter().enumerate() {
        if b.lines.len() >= 2 && is_separator(b.lines[1]) {
            continue;
        }
        let cols = cells(b.lines[0]).len();
        match i.checked_sub(1).map(|p| &bl[p]) {
            Some(prev) if b.after_blank_of_previous && cells(prev.lines[0]).len() == cols => out.push(format!(
                "line {}: the table of line {} is split by a blank line (its rows from line {} render as text)",
                b.line, prev.line, b.line
            )),
            _ => out.push(format!("line {}: table lines without a header and separator row", b.line)),
        }
    }
    out
}

/// A table: header cells and body rows.
struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

/// The tables of `text`, in order.
fn tables(text: &str) -> Vec<Table> {
    blocks(text)
        .into_iter()
        .filter(|b| b.lines.len() >= 2 && is_separator(b.lines[1]))
        .map(|b| Table { header: cells(b.lines[0]), rows: b.lines[2..].iter().map(|l| cells(l)).collect() })
        .collect()
}

/// The one table of `text` whose first header cell is `first`.
fn table(text: &str, first: &str) -> Table {
    let mut t: Vec<Table> = tables(text).into_iter().filter(|t| t.header[0] == first).collect();
    assert_eq!(t.len(), 1, "expected one table with first column '{first}' in:\n{text}");
    t.remove(0)
}

fn strip_ticks(s: &str) -> String {
    s.trim().trim_matches('`').trim().to_string()
}

fn is_ident(s: &str) -> bool {
    // JSON names are snake_case; a unit-carrying name may start with a symbol's capital (`V_m_s`).
    !s.is_empty()
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && s.contains(|c: char| c.is_ascii_lowercase())
}

// ---------------------------------------------------------------------------------------------
// JSON: key paths in the order they are written.

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Null,
    Bool,
    Int,
    Float,
    Str,
    Arr,
    Obj,
}

/// A parsed JSON value that keeps the order of object keys (serde_json's `Value` sorts them).
enum J {
    Leaf(Kind),
    Arr(Vec<J>),
    Obj(Vec<(String, J)>),
}

impl<'de> Deserialize<'de> for J {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<J, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = J;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("JSON")
            }
            fn visit_unit<E>(self) -> Result<J, E> {
                Ok(J::Leaf(Kind::Null))
            }
            fn visit_bool<E>(self, _: bool) -> Result<J, E> {
                Ok(J::Leaf(Kind::Bool))
            }
            fn visit_u64<E>(self, _: u64) -> Result<J, E> {
                Ok(J::Leaf(Kind::Int))
            }
            fn visit_i64<E>(self, _: i64) -> Result<J, E> {
                Ok(J::Leaf(Kind::Int))
            }
            fn visit_f64<E>(self, _: f64) -> Result<J, E> {
                Ok(J::Leaf(Kind::Float))
            }
            fn visit_str<E>(self, _: &str) -> Result<J, E> {
                Ok(J::Leaf(Kind::Str))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut s: A) -> Result<J, A::Error> {
                let mut v = Vec::new();
                while let Some(e) = s.next_element()? {
                    v.push(e);
                }
                Ok(J::Arr(v))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> Result<J, A::Error> {
                let mut v = Vec::new();
                while let Some((k, e)) = m.next_entry::<String, J>()? {
                    v.push((k, e));
                }
                Ok(J::Obj(v))
            }
        }
        d.deserialize_any(V)
    }
}

impl J {
    fn kind(&self) -> Kind {
        match self {
            J::Leaf(k) => *k,
            J::Arr(_) => Kind::Arr,
            J::Obj(_) => Kind::Obj,
        }
    }
}

/// Every key path of `j` in write order, first occurrence only: `a`, `a.b`, `a[].c`.
fn paths_of(j: &J, prefix: &str, out: &mut Vec<(String, Kind)>) {
    match j {
        J::Leaf(_) => {}
        J::Arr(v) => {
            for e in v {
                paths_of(e, &format!("{prefix}[]"), out);
            }
        }
        J::Obj(v) => {
            for (k, e) in v {
                let p = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                if !out.iter().any(|(q, _)| *q == p) {
                    out.push((p.clone(), e.kind()));
                }
                paths_of(e, &p, out);
            }
        }
    }
}

fn json_paths(text: &str) -> Vec<(String, Kind)> {
    let j: J = serde_json::from_str(text).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"));
    let mut out = Vec::new();
    paths_of(&j, "", &mut out);
    out
}

fn code_paths<T: Serialize>(v: &T) -> Vec<(String, Kind)> {
    json_paths(&serde_json::to_string(v).expect("serialises"))
}

// ---------------------------------------------------------------------------------------------
// Representative values: every optional field populated (`full_*`) or left out (`bare_*`).

fn full_status() -> Status {
    Status {
        plant_id: "plant0".into(),
        step_index: 1500,
        sim_time_s: 1.5,
        mode: Mode::FreeRunning,
        paused: false,
        diverged: false,
        watchdog_active: true,
        counters: Counters::default(),
        timing: Timing::default(),
        unstable_modes: vec!["spiral".into()],
        transport: Some(aeroplant_proto::TransportStats::default()),
        flight: Some(full_flight()),
    }
}

fn full_flight() -> aeroplant_proto::FlightStatus {
    aeroplant_proto::FlightStatus {
        v_m_s: 55.0,
        altitude_m: Some(1000.0),
        rho_kg_m3: 1.11,
        mach: 0.16,
        q_pa: 1680.0,
        alpha0_rad: 0.03,
        theta0_rad: 0.03,
        trim_deflections_rad: vec![0.01],
        model_v_m_s: 54.5,
        model_rho_kg_m3: 1.11,
        mach_tables: "aero (Mach 0.15)".into(),
        least_damped_elastic: Some(aeroplant_proto::LeastDampedRoot {
            mode: "elastic:E01".into(),
            re: -0.5,
            im: 20.0,
            damping_ratio: 0.025,
            frequency_hz: 3.18,
        }),
        model_updates: 3,
        moving: true,
        held: Some("at V = 70 m/s: unstable".into()),
        last_update_s: 0.02,
    }
}

fn bare_status() -> Status {
    Status { unstable_modes: vec![], transport: None, flight: None, ..full_status() }
}

fn full_info() -> Info {
    Info {
        plant_id: "plant0".into(),
        protocol_version: PROTOCOL_VERSION,
        model_hash: "9f2c".into(),
        dt_s: 0.001,
        dt_ns: 1_000_000,
        rate_hz: 1000.0,
        mode: Mode::Lockstep,
        surfaces: vec![SurfaceInfo {
            name: "elevator".into(),
            unit: "rad".into(),
            min_rad: -0.35,
            max_rad: 0.35,
            rate_limit_rad_s: 1.0,
        }],
        outputs: vec![OutputInfo { name: "eta_1".into(), unit: "1".into(), label: Some("E01".into()) }],
        n_states: 12,
        fit: Some(FitSummary {
            method: "roger".into(),
            n_lag_states: 24,
            lag_roots: vec![0.06, 0.29],
            k_fit_max: Some(2.0),
            gate_root_error: Some(0.005),
            gate_crossing_error: Some(0.001),
            gate_response_error: Some(0.02),
            gate_passed: Some(true),
        }),
        unstable_modes: vec![UnstableModeInfo {
            name: "spiral".into(),
            re_per_s: 0.031,
            im_rad_s: 0.0,
            time_to_double_s: 22.4,
        }],
        flight: Some(full_flight()),
    }
}

fn bare_info() -> Info {
    let mut i = full_info();
    i.fit = None;
    i.flight = None;
    i.unstable_modes.clear();
    i.outputs[0].label = None;
    i
}

/// Every Control request, each field given. The `match` makes a new variant a compile error
/// here until it is added (and then the README must document it).
fn every_control() -> Vec<Control> {
    let all = vec![
        Control::Reset,
        Control::Pause,
        Control::Resume,
        Control::SetInitialCondition { values: vec![("theta".into(), 0.01)] },
        Control::Step { steps: 10 },
        Control::Gust { axis: "vertical".into(), gradient_m: 10.0, amplitude_m_s: 2.0, t0_s: Some(1.5) },
        Control::SetFlightCondition {
            v_m_s: 55.0,
            altitude_m: Some(1000.0),
            rho_kg_m3: None,
            rate_v_m_s2: Some(1.0),
            rate_altitude_m_s: Some(5.0),
            rate_rho_rel_s: None,
        },
    ];
    for c in &all {
        match c {
            Control::Reset
            | Control::Pause
            | Control::Resume
            | Control::SetInitialCondition { .. }
            | Control::Step { .. }
            | Control::Gust { .. }
            | Control::SetFlightCondition { .. } => {}
        }
    }
    all
}

// ---------------------------------------------------------------------------------------------
// §4 JSON field tables.

/// A documented field: key path, whether the document marks it optional, its type cell.
struct DocField {
    path: String,
    optional: bool,
    ty: String,
}

/// The fields of a `| field | type | meaning |` table: the field cell (a comma-separated list of
/// names), the sub-fields of `array of {a, b?, ...}` (`?`: optional) and the backticked names in
/// the meaning of an `object`.
fn documented_fields(t: &Table) -> Vec<DocField> {
    assert_eq!(t.header[..2], ["field", "type"], "a JSON field table starts with | field | type |");
    let mut out = Vec::new();
    for r in &t.rows {
        let (ty, meaning) = (r[1].as_str(), r.get(2).map_or("", String::as_str));
        let optional = ty.contains("optional");
        for name in r[0].split(',').map(strip_ticks) {
            out.push(DocField { path: name.clone(), optional, ty: ty.to_string() });
            if let (Some(a), Some(b)) = (ty.find('{'), ty.find('}')) {
                for sub in ty[a + 1..b].split(',') {
                    let sub = sub.trim();
                    let id: String = sub.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                    let opt = sub[id.len()..].starts_with('?');
                    out.push(DocField { path: format!("{name}[].{id}"), optional: optional || opt, ty: String::new() });
                }
            } else if ty.starts_with("object") {
                for sub in ticked(meaning).into_iter().filter(|s| is_ident(s)) {
                    let path = format!("{name}.{sub}");
                    if !out.iter().any(|f| f.path == path) {
                        out.push(DocField { path, optional, ty: String::new() });
                    }
                }
            }
        }
    }
    out
}

/// The JSON kinds a type cell allows (None: a type this test does not know).
fn kinds_of_type(ty: &str) -> Option<&'static [Kind]> {
    let ty = ty.trim_start_matches('`');
    Some(match ty.split([' ', ',']).next().unwrap_or("") {
        "u16" | "u32" | "u64" => &[Kind::Int],
        "f64" => &[Kind::Int, Kind::Float],
        "string" => &[Kind::Str],
        "bool" => &[Kind::Bool],
        "object" => &[Kind::Obj],
        "array" => &[Kind::Arr],
        s if s.starts_with('"') => &[Kind::Str],
        _ => return None,
    })
}

/// Findings of one message's field table against the code's JSON: `full` with every optional
/// field populated, `bare` with every field the code may leave out left out.
fn field_table_problems(what: &str, t: &Table, full: &[(String, Kind)], bare: &[(String, Kind)]) -> Vec<String> {
    let doc = documented_fields(t);
    let mut out = Vec::new();
    let documented = |p: &str| doc.iter().find(|f| f.path == p);
    for (p, _) in full {
        if documented(p).is_none() {
            out.push(format!("{what}: the code writes `{p}`, the README's table does not document it"));
        }
    }
    for f in &doc {
        match full.iter().find(|(p, _)| *p == f.path) {
            None => out.push(format!("{what}: the README documents `{}`, the code does not write it", f.path)),
            Some((_, kind)) if !f.ty.is_empty() => match kinds_of_type(&f.ty) {
                None => out.push(format!("{what}: `{}` has a type this test does not know: '{}'", f.path, f.ty)),
                Some(k) if !k.contains(kind) => {
                    out.push(format!("{what}: `{}` is documented as '{}' but written as {kind:?}", f.path, f.ty))
                }
                Some(_) => {}
            },
            Some(_) => {}
        }
    }
    for (p, _) in full {
        if !bare.iter().any(|(q, _)| q == p) && documented(p).is_some_and(|f| !f.optional) {
            out.push(format!("{what}: the code may leave `{p}` out, the README does not mark it optional"));
        }
    }
    let doc_order: Vec<&str> =
        doc.iter().map(|f| f.path.as_str()).filter(|p| full.iter().any(|(q, _)| q == p)).collect();
    let code_order: Vec<&str> = full.iter().map(|(p, _)| p.as_str()).filter(|p| documented(p).is_some()).collect();
    if doc_order != code_order {
        out.push(format!("{what}: fields in README order {doc_order:?}, written in order {code_order:?}"));
    }
    out
}

/// Findings of a JSON example (a ```json block of the section): it must decode as `T` and
/// re-encode to exactly its own text.
fn example_problems<T: JsonMessage + PartialEq + std::fmt::Debug>(what: &str, sec: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut examples = Vec::new();
    let mut cur: Option<String> = None;
    for l in sec.lines() {
        match &mut cur {
            None if l.trim_start().starts_with("```json") => cur = Some(String::new()),
            Some(s) if l.trim_start().starts_with("```") => {
                examples.push(s.trim().to_string());
                cur = None;
            }
            Some(s) => s.push_str(l),
            None => {}
        }
    }
    if examples.is_empty() {
        out.push(format!("{what}: no JSON example"));
    }
    for ex in examples {
        match decode_json::<T>(ex.as_bytes()) {
            Err(e) => out.push(format!("{what}: the README example does not decode: {e}")),
            Ok(v) => {
                let again = String::from_utf8(encode_json(&v).unwrap()).unwrap();
                if again != ex {
                    out.push(format!("{what}: the README example re-encodes differently:\n  {ex}\n  {again}"));
                }
            }
        }
    }
    out
}

/// `op` of a Control example and its key paths.
fn control_ops(jsons: &[String]) -> Vec<(String, Vec<String>)> {
    jsons
        .iter()
        .map(|j| {
            let v: serde_json::Value = serde_json::from_str(j).unwrap_or_else(|e| panic!("not JSON ({e}): {j}"));
            let op = v["op"].as_str().unwrap_or_else(|| panic!("no \"op\" in {j}")).to_string();
            (op, json_paths(j).into_iter().map(|(p, _)| p).collect())
        })
        .collect()
}

/// Findings of the §4.3 request table against every Control variant: the same ops, each example
/// with the keys the code writes (every field given), and each example a valid request.
fn control_problems(sec: &str) -> Vec<String> {
    let t = table(sec, "request");
    let examples: Vec<String> = t.rows.iter().map(|r| strip_ticks(&r[0])).collect();
    let code: Vec<String> = every_control().iter().map(|c| serde_json::to_string(c).unwrap()).collect();
    let (doc, code) = (control_ops(&examples), control_ops(&code));
    let mut out = Vec::new();
    for (op, keys) in &code {
        match doc.iter().find(|(o, _)| o == op) {
            None => out.push(format!("Control: op \"{op}\" has no row in the README's request table")),
            Some((_, k)) if k != keys => {
                out.push(format!("Control \"{op}\": README example keys {k:?}, the code writes {keys:?}"))
            }
            Some(_) => {}
        }
    }
    for (op, _) in &doc {
        if !code.iter().any(|(o, _)| o == op) {
            out.push(format!("Control: the README documents op \"{op}\", the code has no such request"));
        }
    }
    for ex in &examples {
        if let Err(e) = decode_json::<Control>(ex.as_bytes()) {
            out.push(format!("Control: README example {ex} is refused: {e}"));
        }
    }
    out
}

/// Findings of the §4.3 `Reply:` line against ControlReply.
fn control_reply_problems(sec: &str) -> Vec<String> {
    let Some(line) = sec.lines().find(|l| l.starts_with("Reply:")) else {
        return vec!["ControlReply: no 'Reply:' line in §4.3".into()];
    };
    let keys: Vec<String> = code_paths(&ControlReply::ok()).into_iter().map(|(p, _)| p).collect();
    let mut out = Vec::new();
    for ex in ticked(line) {
        let doc: Vec<String> = json_paths(&ex).into_iter().map(|(p, _)| p).collect();
        if doc != keys {
            out.push(format!("ControlReply: README example {ex} has keys {doc:?}, the code writes {keys:?}"));
        }
        if let Err(e) = decode_json::<ControlReply>(ex.as_bytes()) {
            out.push(format!("ControlReply: README example {ex} does not decode: {e}"));
        }
    }
    out
}

fn json_problems(doc: &str) -> Vec<String> {
    let json = section(doc, "## 4. JSON messages");
    let status = section(json, "### 4.1 Status");
    let info = section(json, "### 4.2 Info");
    let control = section(json, "### 4.3 Control");
    let mut out = Vec::new();
    out.extend(field_table_problems(
        "Status",
        &table(status, "field"),
        &code_paths(&full_status()),
        &code_paths(&bare_status()),
    ));
    out.extend(field_table_problems(
        "Info",
        &table(info, "field"),
        &code_paths(&full_info()),
        &code_paths(&bare_info()),
    ));
    out.extend(example_problems::<Status>("Status", status));
    out.extend(example_problems::<Info>("Info", info));
    out.extend(control_problems(control));
    out.extend(control_reply_problems(control));
    out
}

// ---------------------------------------------------------------------------------------------
// §2, §3 binary tables.

fn type_size(ty: &str) -> Option<usize> {
    match ty {
        "u16" => Some(2),
        "u32" => Some(4),
        "u64" => Some(8),
        _ => None,
    }
}

/// (offset, type, field name) of a `| offset | type | field | ... |` table (the field's first
/// word: `version = 2` is `version`).
fn layout(t: &Table) -> Vec<(usize, String, String)> {
    assert_eq!(t.header[..3], ["offset", "type", "field"]);
    t.rows
        .iter()
        .map(|r| {
            let off = r[0].parse().unwrap_or_else(|_| panic!("offset '{}' is not a number", r[0]));
            let field = r[2].split_whitespace().next().unwrap_or("").to_string();
            (off, r[1].clone(), field)
        })
        .collect()
}

/// Findings of a layout: each offset is the previous one plus its type's size, ending in
/// `f64 × <vector>` at `fixed`.
fn contiguity_problems(what: &str, rows: &[(usize, String, String)], fixed: usize, vector: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut next = 0;
    for (i, (off, ty, field)) in rows.iter().enumerate() {
        if *off != next {
            out.push(format!("{what}: `{field}` at offset {off}, the previous fields end at {next}"));
        }
        match type_size(ty) {
            Some(s) => next = off + s,
            None if i + 1 == rows.len() => {
                if *ty != format!("f64 × {vector}") || *off != fixed {
                    out.push(format!(
                        "{what}: last row '{ty}' at {off}, the code's vector is f64 × {vector} at {fixed}"
                    ));
                }
            }
            None => out.push(format!("{what}: `{field}` has a type '{ty}' this test does not know")),
        }
    }
    out
}

/// The field names of a message struct, in order (its serde form).
fn struct_fields<T: Serialize>(v: &T) -> Vec<String> {
    code_paths(v).into_iter().map(|(p, _)| p).collect()
}

/// The bytes of the first fenced block after "Golden example" in `sec`, and the count the
/// sentence before it states ("is these 56 bytes:").
fn golden(sec: &str) -> (Vec<u8>, usize) {
    let start = sec.find("Golden example").expect("a golden example");
    let text = &sec[start..];
    let fence = text.find("```").expect("a fenced hex dump");
    let stated: usize = text[..fence]
        .split("these")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .expect("'is these N bytes'");
    let body = &text[fence + 3..];
    let body = &body[body.find('\n').unwrap() + 1..];
    let body = &body[..body.find("```").expect("end of the hex dump")];
    let bytes = body.split_whitespace().map(|h| u8::from_str_radix(h, 16).expect("hex byte")).collect();
    (bytes, stated)
}

/// Numbers of a heading like "`40 + 8·n` bytes, n ≤ 16, 40…168 bytes": (fixed, cap, min, max).
fn heading_numbers(sec: &str) -> (usize, usize, usize, usize) {
    let h = sec.lines().next().unwrap();
    let num = |s: &str| -> usize {
        let d: String = s.trim_start().chars().take_while(|c| c.is_ascii_digit()).collect();
        d.parse().unwrap_or_else(|_| panic!("no number at '{s}' in '{h}'"))
    };
    let fixed = num(&h[h.find('`').unwrap() + 1..]);
    let cap = num(&h[h.find("n ≤").unwrap() + "n ≤".len()..]);
    let range = &h[h.rfind(", ").unwrap() + 2..];
    let (lo, hi) = range.split_once('…').expect("min…max");
    (fixed, cap, num(lo), num(hi))
}

fn binary_problems(doc: &str) -> Vec<String> {
    let bin = section(doc, "## 2. Binary messages");
    let mut out = Vec::new();

    let header = layout(&table(section(bin, "### 2.1 Header"), "offset"));
    let fields: Vec<(usize, &str, &str)> = header.iter().map(|(o, t, f)| (*o, t.as_str(), f.as_str())).collect();
    if fields != [(0, "u32", "magic"), (4, "u16", "version"), (6, "u16", "kind")] {
        out.push(format!("§2.1: header rows {fields:?}"));
    }
    let header_rows = table(section(bin, "### 2.1 Header"), "offset").rows;
    if !header_rows[0][3].contains(&format!("0x{MAGIC:08X}")) {
        out.push(format!("§2.1: magic is 0x{MAGIC:08X}, the README says '{}'", header_rows[0][3]));
    }
    if !header_rows[1][3].starts_with(&format!("`{PROTOCOL_VERSION}`")) {
        out.push(format!("§2.1: version is {PROTOCOL_VERSION}, the README says '{}'", header_rows[1][3]));
    }
    let kinds = format!("`{}` = Command, `{}` = State", MessageKind::Command.as_u16(), MessageKind::State.as_u16());
    if header_rows[2][3] != kinds {
        out.push(format!("§2.1: kinds are '{kinds}', the README says '{}'", header_rows[2][3]));
    }

    struct Msg<'a> {
        heading: &'a str,
        fixed: usize,
        cap: usize,
        len: fn(usize) -> usize,
        max: usize,
        fields: Vec<String>,
        vector: &'a str,
        decode: fn(&[u8]) -> Option<usize>,
    }
    let msgs = [
        Msg {
            heading: "### 2.2 Command",
            fixed: COMMAND_FIXED_LEN,
            cap: MAX_SURFACES,
            len: command_len,
            max: MAX_COMMAND_LEN,
            fields: struct_fields(&Command::default()),
            vector: "n",
            decode: |b| decode_command(b).ok().map(|c| c.deflections_rad.len()),
        },
        Msg {
            heading: "### 2.3 State",
            fixed: STATE_FIXED_LEN,
            cap: MAX_VALUES,
            len: state_len,
            max: MAX_STATE_LEN,
            fields: struct_fields(&State::default()),
            vector: "n",
            decode: |b| decode_state(b).ok().map(|s| s.values.len()),
        },
    ];
    for m in msgs {
        let sec = section(bin, m.heading);
        let (fixed, cap, lo, hi) = heading_numbers(sec);
        if (fixed, cap, lo, hi) != (m.fixed, m.cap, m.fixed, m.max) {
            out.push(format!(
                "{}: heading says {fixed} + 8·n, n ≤ {cap}, {lo}…{hi} bytes; the code: {} + 8·n, n ≤ {}, {}…{}",
                m.heading, m.fixed, m.cap, m.fixed, m.max
            ));
        }
        let rows = layout(&table(sec, "offset"));
        out.extend(contiguity_problems(m.heading, &rows, m.fixed, m.vector));
        if rows.get(3).map(|r| r.0) != Some(HEADER_LEN) {
            out.push(format!("{}: the body does not start at HEADER_LEN = {HEADER_LEN}", m.heading));
        }
        // The body fields are the struct's, in order; `n` is the vector's length prefix.
        let body: Vec<String> = rows.iter().skip(3).map(|r| r.2.clone()).filter(|f| f != "n").collect();
        if body != m.fields {
            out.push(format!("{}: README fields {body:?}, the struct's {:?}", m.heading, m.fields));
        }
        let (bytes, stated) = golden(sec);
        if bytes.len() != stated {
            out.push(format!("{}: the golden example says {stated} bytes, the dump has {}", m.heading, bytes.len()));
        }
        match (m.decode)(&bytes) {
            None => out.push(format!("{}: the golden bytes do not decode", m.heading)),
            Some(n) if (m.len)(n) != bytes.len() => {
                out.push(format!("{}: {n} values need {} bytes, the dump has {}", m.heading, (m.len)(n), bytes.len()))
            }
            Some(_) => {}
        }
    }

    let iox = section(doc, "## 3. iceoryx2 samples");
    let samples = [
        (
            "### 3.1 `CommandSample`",
            COMMAND_SAMPLE_SIZE,
            vec![
                ("version", offset_of!(CommandSample, version)),
                ("kind", offset_of!(CommandSample, kind)),
                ("pad0", offset_of!(CommandSample, pad0)),
                ("step_index", offset_of!(CommandSample, step_index)),
                ("seq", offset_of!(CommandSample, seq)),
                ("t_send_ns", offset_of!(CommandSample, t_send_ns)),
                ("len", offset_of!(CommandSample, len)),
                ("pad1", offset_of!(CommandSample, pad1)),
                ("deflections_rad", offset_of!(CommandSample, deflections_rad)),
            ],
            "16",
        ),
        (
            "### 3.2 `StateSample`",
            STATE_SAMPLE_SIZE,
            vec![
                ("version", offset_of!(StateSample, version)),
                ("kind", offset_of!(StateSample, kind)),
                ("pad0", offset_of!(StateSample, pad0)),
                ("step_index", offset_of!(StateSample, step_index)),
                ("sim_time_ns", offset_of!(StateSample, sim_time_ns)),
                ("wall_time_ns", offset_of!(StateSample, wall_time_ns)),
                ("seq", offset_of!(StateSample, seq)),
                ("boot_id", offset_of!(StateSample, boot_id)),
                ("cmd_seq_applied", offset_of!(StateSample, cmd_seq_applied)),
                ("flags", offset_of!(StateSample, flags)),
                ("epoch", offset_of!(StateSample, epoch)),
                ("len", offset_of!(StateSample, len)),
                ("pad1", offset_of!(StateSample, pad1)),
                ("values", offset_of!(StateSample, values)),
            ],
            "256",
        ),
    ];
    for (heading, size, code, cap) in samples {
        let sec = section(iox, heading);
        if !sec.lines().next().unwrap().contains(&format!("{size} bytes, align 8")) {
            out.push(format!("{heading}: the heading does not say {size} bytes, align 8"));
        }
        let rows = layout(&table(sec, "offset"));
        let doc: Vec<(&str, usize)> = rows.iter().map(|(o, _, f)| (f.as_str(), *o)).collect();
        if doc != code {
            out.push(format!("{heading}: README (field, offset) {doc:?}, the struct's {code:?}"));
        }
        let last = code.last().unwrap().1;
        out.extend(contiguity_problems(heading, &rows, last, cap));
        if last + 8 * cap.parse::<usize>().unwrap() != size {
            out.push(format!("{heading}: {last} + 8 × {cap} is not the sample size {size}"));
        }
    }
    assert_eq!((size_of::<CommandSample>(), size_of::<StateSample>()), (COMMAND_SAMPLE_SIZE, STATE_SAMPLE_SIZE));
    out
}

// ---------------------------------------------------------------------------------------------
// The tests.

fn assert_none(what: &str, problems: Vec<String>) {
    assert!(problems.is_empty(), "proto/README.md drifted from the code ({what}):\n  {}", problems.join("\n  "));
}

#[test]
fn tables_are_contiguous() {
    assert_none("tables", table_problems(&readme()));
}

#[test]
fn json_tables_and_examples_are_the_code() {
    assert_none("§4 JSON messages", json_problems(&readme()));
}

#[test]
fn binary_tables_are_the_code() {
    assert_none("§2, §3 binary layouts", binary_problems(&readme()));
}

#[test]
fn flag_table_is_the_code() {
    let doc = readme();
    let mut documented = Vec::new();
    for l in doc.lines() {
        let cells: Vec<&str> = l.split('|').map(str::trim).collect();
        // | bit | 0xNN | name | meaning |
        if cells.len() >= 5 && cells[2].starts_with("0x") && cells[1].parse::<u32>().is_ok() {
            let bit: u32 = cells[1].parse().unwrap();
            let value = u32::from_str_radix(&cells[2][2..], 16).unwrap();
            assert_eq!(value, 1 << bit, "README flag row '{l}': value is not 1 << bit");
            documented.push((value, cells[3].to_string()));
        }
    }
    let code: Vec<(u32, String)> = flags::NAMES.iter().map(|(b, n)| (*b, n.to_string())).collect();
    assert_eq!(documented, code, "README flag table vs aeroplant_proto::flags::NAMES");
    assert_eq!(documented.iter().fold(0, |a, (b, _)| a | b), flags::ALL);
}

#[test]
fn counter_list_is_the_code() {
    let doc = readme();
    let listed = ticked(row(&doc, "### 4.1 Status", "counters"));
    // The serialised text keeps the struct's field order (a serde_json Map might not).
    let text = serde_json::to_string(&Counters::default()).unwrap();
    let code: Vec<String> = text.split('"').skip(1).step_by(2).map(str::to_string).collect();
    assert_eq!(listed, code, "README Status counters vs aeroplant_proto::Counters (in field order)");
    // Every counter has its meaning in the list below the table.
    let meanings = &doc[doc.find("Counter meanings").expect("README: Counter meanings")..];
    let meanings = &meanings[..meanings.find("```").unwrap_or(meanings.len())];
    for c in code.iter().filter(|c| *c != "commands_accepted") {
        assert!(meanings.contains(&format!("`{c}`")), "README: no meaning given for counter `{c}`");
    }
}

#[test]
fn mode_names_are_the_code() {
    let doc = readme();
    let code: Vec<String> = Mode::ALL.iter().map(|m| format!("\"{}\"", m.as_str())).collect();
    for heading in ["### 4.1 Status", "### 4.2 Info"] {
        assert_eq!(ticked(row(&doc, heading, "mode")), code, "README {heading} mode names");
    }
    for m in Mode::ALL {
        let json = serde_json::to_string(&m).unwrap();
        assert_eq!(json, format!("\"{}\"", m.as_str()), "JSON name of {m:?}");
        assert_eq!(Mode::from_name(m.as_str()), Some(m));
    }
}

#[test]
fn version_is_the_code() {
    let doc = readme();
    assert!(doc.starts_with(&format!("# aeroplant-proto — wire protocol v{PROTOCOL_VERSION}\n")));
    assert!(doc.contains(&format!("`PROTOCOL_VERSION` (currently **{PROTOCOL_VERSION}**)")));
    assert!(doc.contains(&format!("* v{PROTOCOL_VERSION}: ")), "README history has no line for v{PROTOCOL_VERSION}");
}

// The checks catch drift: each is run on a copy of the README with one known defect.

/// `doc` with `from` replaced by `to` (which must occur).
fn edited(doc: &str, from: &str, to: &str) -> String {
    assert!(doc.contains(from), "the README no longer contains {from:?}");
    doc.replacen(from, to, 1)
}

#[test]
fn a_blank_line_inside_a_table_is_caught() {
    let doc = edited(&readme(), "| `{\"op\":\"pause\"}` |", "\n| `{\"op\":\"pause\"}` |");
    let p = table_problems(&doc);
    assert!(p.len() == 1 && p[0].contains("split by a blank line"), "{p:?}");
    // A new table with its own header after a blank line is fine.
    assert!(table_problems("| a | b |\n|---|---|\n| 1 | 2 |\n\n| c | d |\n|---|---|\n| 3 | 4 |\n").is_empty());
}

#[test]
fn an_undocumented_or_unmarked_json_field_is_caught() {
    let doc = readme();
    // A row removed: the code writes a key the table does not have.
    let row_start = doc.find("| unstable_modes | array of string").expect("Status row unstable_modes");
    let row_end = row_start + doc[row_start..].find('\n').unwrap() + 1;
    let without = format!("{}{}", &doc[..row_start], &doc[row_end..]);
    let p = json_problems(&without);
    assert!(p.iter().any(|m| m.contains("Status: the code writes `unstable_modes`")), "{p:?}");
    // Not marked optional although the code leaves it out when empty.
    let p = json_problems(&edited(&doc, "| array of string, optional |", "| array of string |"));
    assert!(p.iter().any(|m| m.contains("may leave `unstable_modes` out")), "{p:?}");
    // A documented sub-field the code does not write, a wrong type, a wrong order.
    let p = json_problems(&edited(&doc, "`rejected_decode`, ", "`rejected_decode`, `rejected_other`, "));
    assert!(p.iter().any(|m| m.contains("documents `counters.rejected_other`")), "{p:?}");
    let p = json_problems(&edited(&doc, "| n_states | u64 |", "| n_states | string |"));
    assert!(p.iter().any(|m| m.contains("`n_states` is documented as 'string'")), "{p:?}");
    let p = json_problems(&edited(&doc, "| dt_s | f64 |", "| dt_z | f64 |"));
    assert!(p.iter().any(|m| m.contains("documents `dt_z`")) && p.iter().any(|m| m.contains("writes `dt_s`")));
    // A Control request key the code does not have.
    let p = json_problems(&edited(&doc, "{\"op\":\"step\",\"steps\":10}", "{\"op\":\"step\",\"count\":10}"));
    assert!(p.iter().any(|m| m.contains("Control \"step\"")), "{p:?}");
}

#[test]
fn a_wrong_binary_layout_is_caught() {
    let doc = readme();
    let p = binary_problems(&edited(&doc, "| 24 | u64 | t_send_ns |", "| 24 | u32 | t_send_ns |"));
    assert!(p.iter().any(|m| m.contains("`n` at offset 32, the previous fields end at 28")), "{p:?}");
    let p = binary_problems(&edited(&doc, "n ≤ 16, 40…168 bytes", "n ≤ 16, 40…160 bytes"));
    assert!(p.iter().any(|m| m.contains("heading says")), "{p:?}");
    let p = binary_problems(&edited(&doc, "is these\n96 bytes", "is these\n88 bytes"));
    assert!(p.iter().any(|m| m.contains("says 88 bytes, the dump has 96")), "{p:?}");
    let p = binary_problems(&edited(
        &doc,
        "| 60 | u32 | epoch |\n| 64 | u32 | len",
        "| 60 | u32 | reserved |\n| 64 | u32 | len",
    ));
    assert!(p.iter().any(|m| m.contains("3.2 `StateSample`: README (field, offset)")), "{p:?}");
}
