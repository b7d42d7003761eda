//! JSON messages of aeroplant-proto: `decode_json` for `Control`, `Info`, `Status` and
//! `ControlReply` on arbitrary bytes, plus the zenoh key parser `keys::plant_id_from_key` and
//! `PlantId::new` on the same bytes as text.
//!
//! Checks beyond "never panics":
//! * a decoded message re-encodes, and decoding that gives the same message
//!   (decode(encode(x)) == x; JSON has no NaN, so `PartialEq` is exact here);
//! * the encoding is stable: encode(decode(encode(x))) == encode(x);
//! * every error is `ProtoError::Json` (the inputs are far below `MAX_JSON_LEN`);
//! * a valid plant id survives key building and parsing: plant_id_from_key(keys::*(id)) == id.
#![no_main]

use aeroplant_proto::keys::{self, PlantId};
use aeroplant_proto::{decode_json, encode_json, Control, ControlReply, Info, JsonMessage, ProtoError, Status};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    round_trip::<Control>(data);
    round_trip::<Info>(data);
    round_trip::<Status>(data);
    round_trip::<ControlReply>(data);

    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(id) = PlantId::new(text) {
        assert_eq!(id.as_str(), text);
        for key in [keys::state(&id), keys::command(&id), keys::alive(&id), keys::iox_command_event(&id)] {
            assert_eq!(keys::plant_id_from_key(&key).as_ref(), Some(&id), "{key}");
        }
    }
    if let Some(id) = keys::plant_id_from_key(text) {
        assert!(PlantId::new(id.as_str()).is_ok());
        assert!(text.starts_with(&format!("{}/{}/", keys::PREFIX, id.as_str())), "{text:?} -> {id}");
    }
});

fn round_trip<T: JsonMessage + PartialEq + std::fmt::Debug>(data: &[u8]) {
    let x = match decode_json::<T>(data) {
        Ok(x) => x,
        Err(ProtoError::Json { .. }) => return,
        Err(e) => panic!("{}: unexpected error kind: {e}", T::NAME),
    };
    let bytes = encode_json(&x).unwrap_or_else(|e| panic!("{}: decoded but does not encode: {e}", T::NAME));
    let y = decode_json::<T>(&bytes).unwrap_or_else(|e| {
        panic!("{}: own encoding does not decode: {e}\n{}", T::NAME, String::from_utf8_lossy(&bytes))
    });
    assert_eq!(x, y, "{}: decode(encode(x)) != x; encoding {}", T::NAME, String::from_utf8_lossy(&bytes));
    assert_eq!(encode_json(&y).unwrap(), bytes, "{}: encoding not stable", T::NAME);
}
