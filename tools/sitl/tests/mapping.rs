//! The actuator → surface map: the documented table, arithmetic, validation messages.

use aeroplant_sitl::mapping::*;

/// The example table of the module documentation (kept identical).
const MALE_UAV_PWM: &str = r#"
input = "pwm"

[[pwm]]
channel = 1
min_us = 1100
trim_us = 1520
max_us = 1900

[[surface]]
name = "aileron_L"
min_rad = -0.35
max_rad = 0.35
mix = [{ channel = 0, gain_rad = -0.349 }]

[[surface]]
name = "aileron_R"
min_rad = -0.35
max_rad = 0.35
mix = [{ channel = 0, gain_rad = 0.349 }]

[[surface]]
name = "ruddervator_L"
min_rad = -0.436
max_rad = 0.436
mix = [{ channel = 1, gain_rad = 0.262 }, { channel = 3, gain_rad = 0.175 }]

[[surface]]
name = "ruddervator_R"
min_rad = -0.436
max_rad = 0.436
mix = [{ channel = 1, gain_rad = 0.262 }, { channel = 3, gain_rad = -0.175 }]
"#;

/// The male-uav case's surface names, read from its manifest (`[[controls]] name`).
fn male_uav_surfaces() -> Vec<String> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cases/male-uav/manifest.toml");
    let text = std::fs::read_to_string(path).expect("the male-uav manifest");
    let v: toml::Value = toml::from_str(&text).unwrap();
    v["controls"].as_array().unwrap().iter().map(|c| c["name"].as_str().unwrap().to_string()).collect()
}

fn mapping(text: &str) -> Result<Mapping, MappingError> {
    let table: MappingTable = toml::from_str(text).unwrap();
    let names = male_uav_surfaces();
    let names: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
    Mapping::new(table, Some(&names))
}

#[test]
fn documented_table_matches_the_male_uav_case_and_the_docs() {
    assert_eq!(male_uav_surfaces(), ["aileron_L", "aileron_R", "ruddervator_L", "ruddervator_R"]);
    let doc = include_str!("../src/mapping.rs");
    let doc_toml: String = doc
        .lines()
        .skip_while(|l| *l != "//! ```toml")
        .skip(1)
        .take_while(|l| *l != "//! ```")
        .map(|l| l.strip_prefix("//! ").unwrap_or("").to_string() + "\n")
        .collect();
    assert_eq!(doc_toml.trim(), MALE_UAV_PWM.trim(), "the test's table is the documented one");
    let m = mapping(MALE_UAV_PWM).unwrap();
    assert_eq!(m.surface_names().collect::<Vec<_>>(), male_uav_surfaces());
}

#[test]
fn pwm_normalisation_with_trim_and_mixing() {
    let m = mapping(MALE_UAV_PWM).unwrap();
    let mut pwm = [1500u16; 16];
    let mut d = [0.0; 4];
    // channel 1 (elevator) at its own trim 1520, rudder centred, aileron centred
    pwm[1] = 1520;
    m.map_pwm(&pwm, &mut d).unwrap();
    assert_eq!(d, [0.0; 4]);
    // full up on channel 1's calibrated max (1900): both ruddervators +0.262
    pwm[1] = 1900;
    m.map_pwm(&pwm, &mut d).unwrap();
    assert_eq!(d, [0.0, 0.0, 0.262, 0.262]);
    // below trim uses the lower half: (1310 − 1520)/(1520 − 1100) = −0.5
    pwm[1] = 1310;
    m.map_pwm(&pwm, &mut d).unwrap();
    assert!((d[2] + 0.131).abs() < 1e-15 && (d[3] + 0.131).abs() < 1e-15, "{d:?}");
    // rudder only (default calibration 1000/1500/2000): opposite ruddervators
    pwm[1] = 1520;
    pwm[3] = 1750;
    m.map_pwm(&pwm, &mut d).unwrap();
    assert!((d[2] - 0.0875).abs() < 1e-15 && (d[3] + 0.0875).abs() < 1e-15, "{d:?}");
    // elevator + rudder beyond the limit: clamped to ±0.436
    pwm[1] = 1900;
    pwm[3] = 2000;
    m.map_pwm(&pwm, &mut d).unwrap();
    assert_eq!((d[2], d[3]), (0.436, 0.262 - 0.175));
    // ailerons antisymmetric; beyond the PWM range clamps u to ±1
    pwm[0] = 2200;
    m.map_pwm(&pwm, &mut d).unwrap();
    assert_eq!((d[0], d[1]), (-0.349, 0.349));
    // PWM 0 (output not configured) reads as centred
    pwm = [0; 16];
    m.map_pwm(&pwm, &mut d).unwrap();
    assert_eq!(d, [0.0; 4]);
    assert_eq!(m.normalise_pwm(40, 1900), 0.0);
}

#[test]
fn px4_controls_map_directly() {
    let m = mapping(
        r#"
input = "px4"
[[surface]]
name = "ruddervator_L"
min_rad = -0.3
max_rad = 0.3
mix = [{ channel = 5, gain_rad = 0.25 }]
[[surface]]
name = "aileron_R"
min_rad = -0.2
max_rad = 0.25
mix = [{ channel = 15, gain_rad = -0.5 }]
"#,
    )
    .unwrap();
    let mut c = [0.0f32; 16];
    c[5] = -0.5;
    c[15] = 3.0; // out of range: clamped to 1 before the gain, then to the limit
    let mut d = [0.0; 2];
    m.map_px4(&c, &mut d).unwrap();
    assert_eq!(d, [-0.125, -0.2]);
    c[5] = f32::NAN;
    let e = m.map_px4(&c, &mut d).unwrap_err();
    assert_eq!(e.to_string(), "mapping: channel 5 value NaN is not finite");
    let mut short = [0.0; 1];
    assert_eq!(m.map_px4(&[0.0; 16], &mut short), Err(MapError::OutputLen { len: 1, surfaces: 2 }));
    assert_eq!(
        m.map_pwm(&[1500; 16], &mut d).unwrap_err().to_string(),
        "mapping: the table's input is px4, the values are pwm"
    );
}

fn err(text: &str) -> String {
    mapping(text).unwrap_err().to_string()
}

#[test]
fn validation_errors_name_the_surface_channel_and_field() {
    let head = "input = \"pwm\"\n";
    let surf = |name: &str, min: &str, max: &str, mix: &str| {
        format!("[[surface]]\nname = \"{name}\"\nmin_rad = {min}\nmax_rad = {max}\nmix = [{mix}]\n")
    };
    let ok = surf("aileron_L", "-0.3", "0.3", "{ channel = 0, gain_rad = 0.3 }");
    assert!(mapping(&format!("{head}{ok}")).is_ok());
    assert_eq!(err(&format!("{head}surface = []\n")), "mapping: no [[surface]] entries");
    assert_eq!(err(&format!("{head}{ok}{ok}")), "mapping: surface aileron_L listed twice");
    assert_eq!(
        err(&format!("{head}{}", surf("elevator", "-0.3", "0.3", "{ channel = 0, gain_rad = 0.3 }"))),
        "mapping: surface elevator is not a surface of the plant (aileron_L, aileron_R, ruddervator_L, ruddervator_R)"
    );
    assert_eq!(
        err(&format!("{head}{}", surf("aileron_L", "-0.3", "0.3", ""))),
        "mapping: surface aileron_L: mix is empty"
    );
    assert_eq!(
        err(&format!("{head}{}", surf("aileron_L", "-0.3", "0.3", "{ channel = 32, gain_rad = 0.3 }"))),
        "mapping: surface aileron_L: channel 32 out of range (the pwm input has channels 0..32)"
    );
    assert_eq!(
        err(&format!("input = \"px4\"\n{}", surf("aileron_R", "-0.3", "0.3", "{ channel = 16, gain_rad = 0.3 }"))),
        "mapping: surface aileron_R: channel 16 out of range (the px4 input has channels 0..16)"
    );
    assert_eq!(
        err(&format!(
            "{head}{}",
            surf("aileron_L", "-0.3", "0.3", "{ channel = 2, gain_rad = 0.3 }, { channel = 2, gain_rad = 0.1 }")
        )),
        "mapping: surface aileron_L: channel 2 appears twice in mix"
    );
    assert_eq!(
        err(&format!("{head}{}", surf("aileron_L", "-0.3", "0.3", "{ channel = 2, gain_rad = nan }"))),
        "mapping: surface aileron_L: gain_rad = NaN is not finite"
    );
    assert_eq!(
        err(&format!("{head}{}", surf("aileron_L", "-inf", "0.3", "{ channel = 2, gain_rad = 1 }"))),
        "mapping: surface aileron_L: min_rad = -inf is not finite"
    );
    assert_eq!(
        err(&format!("{head}{}", surf("aileron_L", "0.3", "-0.3", "{ channel = 2, gain_rad = 1 }"))),
        "mapping: surface aileron_L: limits min_rad = 0.3, max_rad = -0.3 must satisfy min_rad < 0 < max_rad"
    );
    assert_eq!(
        err(&format!("{head}[[pwm]]\nchannel = 4\ntrim_us = 2100\n{ok}")),
        "mapping: pwm channel 4: min_us = 1000, trim_us = 2100, max_us = 2000 must satisfy min_us < trim_us < max_us"
    );
    assert_eq!(
        err(&format!("{head}[[pwm]]\nchannel = 4\n[[pwm]]\nchannel = 4\n{ok}")),
        "mapping: pwm channel 4: calibrated twice"
    );
    assert_eq!(
        err(&format!("{head}[[pwm]]\nchannel = 40\n{ok}")),
        "mapping: pwm channel 40: out of range (channels 0..32)"
    );
    assert_eq!(
        err(&format!("input = \"px4\"\n[[pwm]]\nchannel = 1\n{ok}")),
        "mapping: [[pwm]] calibration given but input = \"px4\""
    );
    // a typo in a field name is caught by the parser, naming the field
    let typo = format!("{head}[[surface]]\nname = \"aileron_L\"\nmin_rad = -0.3\nmax_rad = 0.3\nmix = []\ngain = 1\n");
    let e = toml::from_str::<MappingTable>(&typo).unwrap_err().to_string();
    assert!(e.contains("unknown field `gain`"), "{e}");
}

#[test]
fn json_form_round_trips() {
    let m = mapping(MALE_UAV_PWM).unwrap();
    let json = serde_json::to_string(m.table()).unwrap();
    let back: MappingTable = serde_json::from_str(&json).unwrap();
    assert_eq!(&back, m.table());
}
