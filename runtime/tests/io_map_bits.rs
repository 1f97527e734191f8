//! `bit = N`: a `bool` that is one bit of a register, as PLCs pack status words. Bad `bit`
//! values are refused with their exact messages; the bits decode through the in-memory bank
//! with quality like any tag; bits of one register are read by one request, and two signals
//! on one bit overlap.

use runtime::image::{Image, Quality};
use runtime::io_map::{IoMap, SignalId, register_table};
use runtime::modbus::FunctionCode;
use runtime::transport::{MemoryBank, Transport};

const DEVICE: &str = "[device]\nhost = \"127.0.0.1\"\nport = 502\nunit_id = 1\ntimeout_ms = 100\n";

/// A map of `DEVICE` and `signals`; the signals start at line 6.
fn map(signals: &str) -> Result<IoMap, String> {
    IoMap::parse("bits.toml", &format!("{DEVICE}{signals}"), &[]).map_err(|e| e.to_string())
}

fn id(map: &IoMap, name: &str) -> SignalId {
    match map.signal(name) {
        Some(id) => id,
        None => panic!("no signal {name}"),
    }
}

/// Three status bits of input register 2 and a counter next to it.
const STATUS: &str = r#"
[[signal]]
name = "ready"
table = "input_register"
address = 2
type = "bool"
bit = 0

[[signal]]
name = "fault"
table = "input_register"
address = 2
type = "bool"
bit = 2

[[signal]]
name = "running"
table = "input_register"
address = 2
type = "bool"
bit = 15

[[signal]]
name = "count"
table = "input_register"
address = 3
type = "u16"
"#;

#[test]
fn bad_bit_values_are_refused_with_file_line_key() {
    // (the keys after the name on line 8; the message)
    let cases: &[(&str, &str)] = &[
        (
            "table = \"input_register\"\naddress = 0\ntype = \"bool\"\nbit = 16",
            r#"bits.toml:12: signal "s": key "bit": 16 is outside 0..=15: a register has 16 bits; bit 16 of a 32-bit double word at address 0 is `bit = 0` of one of its registers: at address 0 when the high word comes first (word_order = "big"), at address 1 when the low word comes first ("little")"#,
        ),
        (
            "table = \"input_register\"\naddress = 1024\ntype = \"bool\"\nbit = 31",
            r#"bits.toml:12: signal "s": key "bit": 31 is outside 0..=15: a register has 16 bits; bit 31 of a 32-bit double word at address 1024 is `bit = 15` of one of its registers: at address 1024 when the high word comes first (word_order = "big"), at address 1025 when the low word comes first ("little")"#,
        ),
        (
            "table = \"input_register\"\naddress = 0\ntype = \"bool\"\nbit = 32",
            r#"bits.toml:12: signal "s": key "bit": 32 is outside 0..=15"#,
        ),
        (
            "table = \"input_register\"\naddress = 0\ntype = \"bool\"\nbit = -1",
            r#"bits.toml:12: signal "s": key "bit": -1 is outside 0..=15"#,
        ),
        (
            "table = \"input_register\"\naddress = 0\ntype = \"u16\"\nbit = 3",
            r#"bits.toml:12: signal "s": key "bit": applies to type bool in a register table (input_register or holding_register) only, not type u16"#,
        ),
        (
            "table = \"discrete_input\"\naddress = 0\ntype = \"bool\"\nbit = 3",
            r#"bits.toml:12: signal "s": key "bit": applies to type bool in a register table (input_register or holding_register) only, not discrete_input"#,
        ),
        (
            "table = \"holding_register\"\naddress = 0\ntype = \"bool\"\nbit = 3",
            r#"bits.toml:12: signal "s": key "bit": a bit of a register can only be read (writing one bit would rewrite the whole register); access must be "read""#,
        ),
        (
            "table = \"holding_register\"\naddress = 0\ntype = \"bool\"",
            r#"bits.toml:11: signal "s": key "type": type bool needs a bit table (coil or discrete_input), not holding_register; a bit of a register needs `bit = N`"#,
        ),
        (
            "table = \"input_register\"\naddress = 0\ntype = \"bool\"\nbit = \"2\"",
            r#"bits.toml:12: signal "s": key "bit": wrong type: string "2", expected an integer"#,
        ),
    ];
    for (keys, expected) in cases {
        let text = format!("\n[[signal]]\nname = \"s\"\n{keys}\n");
        match map(&text) {
            Ok(_) => panic!("accepted:\n{keys}"),
            Err(e) => assert_eq!(e, *expected, "{keys}"),
        }
    }
}

#[test]
fn distinct_bits_share_a_register_and_one_bit_is_taken_once() {
    let m = map(STATUS).expect("distinct bits of one register");
    assert_eq!(m.len(), 4);
    assert_eq!(m[id(&m, "fault")].bit, Some(2));

    let same_bit = format!(
        "{STATUS}\n[[signal]]\nname = \"again\"\ntable = \"input_register\"\naddress = 2\ntype = \"bool\"\nbit = 2\n"
    );
    assert_eq!(
        map(&same_bit).err().as_deref(),
        Some(
            r#"bits.toml:39: signal "again": key "bit": is the same bit as signal "fault" (input_register 2 bit 2)"#
        )
    );
    // A whole register where bits are mapped, and a bit inside a 32-bit value, overlap.
    let word_on_bits = format!(
        "{STATUS}\n[[signal]]\nname = \"word\"\ntable = \"input_register\"\naddress = 2\ntype = \"u16\"\n"
    );
    assert_eq!(
        map(&word_on_bits).err().as_deref(),
        Some(
            r#"bits.toml:37: signal "word": key "address": overlaps signal "ready" (input_register 2)"#
        )
    );
    let bit_in_u32 = "\n[[signal]]\nname = \"wide\"\ntable = \"input_register\"\naddress = 0\ntype = \"u32\"\n\n[[signal]]\nname = \"b\"\ntable = \"input_register\"\naddress = 1\ntype = \"bool\"\nbit = 0\n";
    assert_eq!(
        map(bit_in_u32).err().as_deref(),
        Some(
            r#"bits.toml:16: signal "b": key "address": overlaps signal "wide" (input_register 1)"#
        )
    );
}

#[test]
fn bits_of_one_register_are_one_request_and_decode_with_quality() {
    let m = map(STATUS).expect("map");
    let plan = runtime::plan::Plan::new(&m, &[]).expect("plan");
    assert_eq!(plan.reads().len(), 1, "{:?}", plan.reads());
    let r = plan.reads()[0];
    assert_eq!(
        (r.function, r.address, r.quantity),
        (FunctionCode::ReadInputRegisters, 2, 2)
    );

    let mut bank = MemoryBank::for_map(&m);
    let mut image = Image::new(&m, &[]).expect("image");
    let (ready, fault, running, count) = (
        id(&m, "ready"),
        id(&m, "fault"),
        id(&m, "running"),
        id(&m, "count"),
    );
    bank.input_registers_mut()[2] = 0b1000_0000_0000_0101; // bits 0, 2 and 15
    bank.input_registers_mut()[3] = 77;
    let report = image.read_inputs(&mut bank, 1_000);
    assert_eq!((report.requests, report.failed), (1, 0));
    assert_eq!(bank.counters().requests, 1);
    for sig in [ready, fault, running] {
        assert_eq!(image.bit(sig), Some(true), "{}", m[sig].name);
        assert_eq!(image.quality(sig), Quality::Good);
        assert_eq!(image.tag(sig).expect("tag").time_ns, 1_000);
    }
    assert_eq!(image.value(count), Some(77.0));

    bank.input_registers_mut()[2] = 0b0000_0000_0000_0001; // only bit 0
    image.read_inputs(&mut bank, 2_000);
    assert_eq!(
        [ready, fault, running].map(|s| image.bit(s)),
        [Some(true), Some(false), Some(false)]
    );
    assert_eq!(image.tag(fault).expect("tag").raw, 0);

    // A device that refuses the read (IllegalDataAddress: it has only registers 0..3): every
    // bit of the register is Bad, like any tag.
    let mut short = MemoryBank::new(0, 0, 3, 0);
    let report = image.read_inputs(&mut short, 3_000);
    assert_eq!((report.requests, report.failed), (1, 1));
    assert_eq!(short.counters().exceptions, 1);
    for sig in [ready, fault, running, count] {
        assert_eq!(image.quality(sig), Quality::Bad, "{}", m[sig].name);
        assert_eq!(image.bit(sig), None);
    }
}

#[test]
fn the_register_table_shows_the_bit() {
    let m = map(STATUS).expect("map");
    let table = register_table(&m);
    for (name, notation) in [
        ("ready", "30003.0"),
        ("fault", "30003.2"),
        ("running", "30003.15"),
    ] {
        let row = table
            .lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_else(|| panic!("no row {name}:\n{table}"));
        assert!(row.contains(notation), "{row}");
    }
}
