//! The process image's description against the repository's `io_map.toml`, and the code
//! generated from it: the required lists, binding, decoding, distrust and `all_good`, checked
//! through the serialized form of `ProcessInputs` (so a field the generated code forgot would
//! show).

use std::collections::BTreeSet;

use runtime::image::Image;
use runtime::io_map::{Access, DataType, IoMap, Kind};
use runtime::process::{BindError, Binding, Class, ProcessInputs, SIGNALS, required_signals};
use runtime::transport::MemoryBank;
use serde_json::Value;

fn default_map_text() -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("io_map.toml");
    std::fs::read_to_string(path).expect("the repository's io_map.toml")
}

/// The default map's text without the `[[signal]]` block of `name`.
fn without(text: &str, name: &str) -> String {
    let head = format!("[[signal]]\nname = \"{name}\"\n");
    let start = text
        .find(&head)
        .unwrap_or_else(|| panic!("{name} not in the map"));
    let end = text[start + head.len()..]
        .find("[[signal]]")
        .map_or(text.len(), |i| start + head.len() + i);
    format!("{}{}", &text[..start], &text[end..])
}

fn parse(file: &str, text: &str, stepping: bool) -> IoMap {
    IoMap::parse(file, text, required_signals(stepping)).unwrap_or_else(|e| panic!("{e}"))
}

/// The inputs decoded from an image of `map` whose registers all read 0 (every tag Good).
fn decoded(map: &IoMap, binding: &Binding) -> ProcessInputs {
    let mut image = Image::new(map, &[]).expect("image");
    let mut bank = MemoryBank::for_map(map);
    let read = image.read_inputs(&mut bank, 1);
    assert!(read.first_error.is_none(), "{read:?}");
    binding.decode(&image)
}

/// The top-level fields of `ProcessInputs`, as serialized, with their `good` flags.
fn goods(inputs: &ProcessInputs) -> Vec<(String, bool)> {
    let Value::Object(fields) = serde_json::to_value(inputs).expect("serializes") else {
        panic!("not an object");
    };
    fields
        .into_iter()
        .map(|(k, v)| {
            let good = v["good"]
                .as_bool()
                .unwrap_or_else(|| panic!("{k}: no good flag"));
            (k, good)
        })
        .collect()
}

#[test]
fn the_default_map_has_every_required_signal_and_each_described_one_with_its_kind() {
    let text = default_map_text();
    let all = IoMap::parse("io_map.toml", &text, &[]).unwrap_or_else(|e| panic!("{e}"));
    let names: BTreeSet<&str> = SIGNALS.iter().map(|s| s.name).collect();
    assert_eq!(names.len(), SIGNALS.len(), "a name is described twice");
    for spec in SIGNALS {
        assert!(!spec.doc().is_empty(), "{} has no doc", spec.name);
        let Some(id) = all.signal(spec.name) else {
            assert!(
                !spec.class.is_required(true),
                "{} ({}) is not in io_map.toml",
                spec.name,
                spec.class.name()
            );
            continue;
        };
        let s = &all[id];
        assert_eq!(
            s.data_type == DataType::Bool,
            spec.kind.io_kind() == Kind::Bit,
            "{}: kind {:?}, map type {}",
            spec.name,
            spec.kind,
            s.data_type
        );
        assert_eq!(s.access, spec.access, "{}", spec.name);
    }
    // The map loads with either required list, and binds for either kind of clock.
    for stepping in [false, true] {
        let map = parse("io_map.toml", &text, stepping);
        Binding::bind(&map, stepping).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn required_lists_follow_the_classes() {
    for stepping in [false, true] {
        let want: Vec<_> = SIGNALS
            .iter()
            .filter(|s| s.class.is_required(stepping))
            .map(|s| s.required())
            .collect();
        assert_eq!(required_signals(stepping), want.as_slice());
    }
    let extra: Vec<&str> = required_signals(true)
        .iter()
        .filter(|r| !required_signals(false).contains(r))
        .map(|r| r.name)
        .collect();
    assert_eq!(extra, ["step"]);
    // Optional signals are never required.
    for name in ["watchdog_tripped", "status"] {
        assert!(
            required_signals(true).iter().all(|r| r.name != name),
            "{name}"
        );
    }
}

#[test]
fn serialized_fields_are_the_described_inputs() {
    let map = parse("io_map.toml", &default_map_text(), true);
    let binding = Binding::bind(&map, true).expect("binds");
    let fields: BTreeSet<String> = goods(&decoded(&map, &binding))
        .into_iter()
        .map(|(k, _)| k)
        .collect();
    let described: BTreeSet<String> = SIGNALS
        .iter()
        .filter(|s| s.access == Access::Read)
        .map(|s| s.field.split('.').next().unwrap_or(s.field).to_owned())
        .collect();
    assert_eq!(fields, described);
}

#[test]
fn distrust_marks_every_input_not_good() {
    let map = parse("io_map.toml", &default_map_text(), true);
    let binding = Binding::bind(&map, true).expect("binds");
    let mut inputs = decoded(&map, &binding);
    let before = goods(&inputs);
    assert!(before.iter().all(|(_, g)| *g), "{before:?}");
    assert!(inputs.all_good());
    inputs.distrust();
    let after = goods(&inputs);
    assert_eq!(after.len(), before.len());
    for (field, good) in &after {
        assert!(!good, "{field} is still good after distrust");
    }
    assert!(!inputs.all_good());
}

#[test]
fn all_good_is_false_when_any_gating_input_is_not_good() {
    let map = parse("io_map.toml", &default_map_text(), true);
    let binding = Binding::bind(&map, true).expect("binds");
    let inputs = decoded(&map, &binding);
    let json = serde_json::to_value(inputs).expect("serializes");
    for (field, _) in goods(&inputs) {
        let mut one_bad = json.clone();
        one_bad[&field]["good"] = Value::Bool(false);
        let one_bad: ProcessInputs = serde_json::from_value(one_bad).expect("deserializes");
        // A group gates as a whole; a standalone field by its class.
        let gates = SIGNALS
            .iter()
            .filter(|s| s.field == field || s.field.starts_with(&format!("{field}.")))
            .any(|s| s.field != field || s.class.gates_control());
        assert_eq!(one_bad.all_good(), !gates, "{field} not good");
    }
}

#[test]
fn unmapped_optional_signals_read_as_their_fallback() {
    let text = without(&without(&default_map_text(), "watchdog_tripped"), "status");
    let map = parse("no_optional.toml", &text, false);
    let binding = Binding::bind(&map, false).expect("binds without optional signals");
    let inputs = decoded(&map, &binding);
    assert_eq!(inputs.watchdog_tripped.get(), Some(false));
    // No status word (as on a real plant): the air meters the map has are counted.
    assert!(inputs.meters.good && inputs.meters.value.air_counted);
    assert!(inputs.all_good());
    // Without the air meters too, air is not counted.
    let air = [
        "air_energy_vibration_conveyor",
        "air_energy_vacuum_pump_1",
        "air_energy_vacuum_pump_2",
    ];
    let text = air.iter().fold(text, |t, name| without(&t, name));
    let map = parse("no_air.toml", &text, false);
    let binding = Binding::bind(&map, false).expect("binds without air meters");
    let inputs = decoded(&map, &binding);
    assert!(inputs.meters.good && !inputs.meters.value.air_counted);
}

#[test]
fn a_missing_or_mistyped_signal_is_refused_by_name_and_class() {
    let text = default_map_text();
    let no_step = parse("no_step.toml", &without(&text, "step"), false);
    // A realtime binding needs no `step`; it holds its handle when mapped.
    let realtime = Binding::bind(&no_step, false).expect("binds without step");
    assert!(realtime.outputs().step.is_none());
    let full = parse("io_map.toml", &text, false);
    assert!(
        Binding::bind(&full, false)
            .expect("binds")
            .outputs()
            .step
            .is_some()
    );
    assert_eq!(
        Binding::bind(&no_step, true).map(|_| ()),
        Err(BindError::Missing {
            file: "no_step.toml".into(),
            name: "step",
            class: Class::Lockstep,
        })
    );
    let e = Binding::bind(&no_step, true).map(|_| ()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "no_step.toml: signal \"step\" (class lockstep) is required by the lockstep and virtual clocks but not in the map"
    );
    // Loaded without any required list, a map can hold an optional signal of another kind.
    let mistyped = text.replace(
        "name = \"watchdog_tripped\"\ntable = \"discrete_input\"\naddress = 8\ntype = \"bool\"",
        "name = \"watchdog_tripped\"\ntable = \"input_register\"\naddress = 60\ntype = \"u16\"",
    );
    assert_ne!(mistyped, text);
    let map = IoMap::parse("mistyped.toml", &mistyped, &[]).unwrap_or_else(|e| panic!("{e}"));
    let e = Binding::bind(&map, false).map(|_| ()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "mistyped.toml: signal \"watchdog_tripped\": the control program needs a bit it reads, found type u16 with access \"read\""
    );
}

/// Every optional input field outside the counter groups says what the program does without
/// it (the text a demoted or an unmapped one falls back to, printed by `map check`) and what
/// it adds. A group member's fallback is its group's (e.g. the metering's).
#[test]
fn every_optional_signal_says_what_the_program_does_without_it() {
    use runtime::process::{Class, SIGNALS};
    let optional = SIGNALS
        .iter()
        .filter(|s| s.class == Class::Optional && !s.field.contains('.'));
    let mut n = 0;
    for s in optional {
        let without = s.without().unwrap_or_default();
        assert!(!without.is_empty(), "{}: no \"Unmapped: \" text", s.name);
        assert!(!s.adds().is_empty(), "{}: says nothing it adds", s.name);
        assert!(!s.adds().contains("Unmapped"), "{}", s.name);
        n += 1;
    }
    assert!(n >= 8, "{n} optional input fields");
}
