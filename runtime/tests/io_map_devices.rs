//! Several devices per map: `[[device]]` entries with names, each signal on its device
//! (`device = "name"`; default the only device), each device its own address space and its
//! own requests in the plan; every mistake named with file, line and key. A single
//! `[device]` stays valid, named `device` unless it names itself.

use runtime::image::Image;
use runtime::io_map::{DEFAULT_DEVICE_NAME, IoMap, Table};
use runtime::plan::Plan;
use runtime::transport::MemoryBank;

const TWO: &str = r#"[[device]]
name = "module_1"
host = "127.0.0.1"
port = 5021
unit_id = 1
timeout_ms = 50

[[device]]
name = "module_2"
host = "127.0.0.1"
port = 5022
unit_id = 2
timeout_ms = 80
max_gap = 0

[[signal]]
name = "a"
device = "module_1"
table = "holding_register"
address = 0
type = "u16"
access = "read"

[[signal]]
name = "b"
device = "module_1"
table = "holding_register"
address = 2
type = "u16"
access = "read"

[[signal]]
name = "c"
device = "module_2"
table = "holding_register"
address = 0
type = "u16"
access = "read"

[[signal]]
name = "d"
device = "module_2"
table = "holding_register"
address = 2
type = "u16"
access = "read"

[[signal]]
name = "e"
device = "module_2"
table = "coil"
address = 0
type = "bool"
"#;

#[test]
fn two_devices_each_with_its_own_addresses_and_requests() {
    let map = IoMap::parse("two.toml", TWO, &[]).unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = map.devices().iter().map(|d| d.name.as_str()).collect();
    assert_eq!(names, ["module_1", "module_2"]);
    let (m1, m2) = (
        map.device_named("module_1").expect("module_1"),
        map.device_named("module_2").expect("module_2"),
    );
    assert_eq!(
        map.device_by_id(m2)
            .map(|d| (d.port, d.unit_id, d.timeout_ms)),
        Some((5022, 2, 80))
    );
    // (signal, device): "a" and "c" share holding register 0, on two devices.
    for (signal, device) in [("a", m1), ("b", m1), ("c", m2), ("d", m2), ("e", m2)] {
        assert_eq!(
            map[map.signal(signal).expect(signal)].device,
            device,
            "{signal}"
        );
    }
    // Module 1 bridges its gap of 1 (default max_gap 8): one read; module 2 (max_gap 0) does
    // not: two reads; a request never spans devices. (device, table, address, quantity).
    let plan = Plan::new(&map, &[]).expect("plan");
    let reads: Vec<_> = plan
        .reads()
        .iter()
        .map(|r| (r.device, r.table, r.address, r.quantity))
        .collect();
    assert_eq!(
        reads,
        [
            (m1, Table::HoldingRegister, 0, 3),
            (m2, Table::HoldingRegister, 0, 1),
            (m2, Table::HoldingRegister, 2, 1),
        ]
    );
    let writes: Vec<_> = plan.writes().iter().map(|r| (r.device, r.table)).collect();
    assert_eq!(writes, [(m2, Table::Coil)]);
    // The I/O image reads each device through its own transport: module 2's bank answers
    // only module 2's requests.
    let mut image = Image::new(&map, &[]).expect("image");
    let (mut bank_1, mut bank_2) = (MemoryBank::for_map(&map), MemoryBank::for_map(&map));
    bank_1.holding_registers_mut()[0] = 11;
    bank_2.holding_registers_mut()[0] = 22;
    assert_eq!(image.read_device(m1, &mut bank_1, 1).requests, 1);
    assert_eq!(image.read_device(m2, &mut bank_2, 1).requests, 2);
    let value = |name: &str| image.value(map.signal(name).expect(name));
    assert_eq!((value("a"), value("c")), (Some(11.0), Some(22.0)));
}

#[test]
fn a_single_device_is_the_default_of_every_signal() {
    let one = TWO
        .replacen("[[device]]\nname = \"module_1\"\n", "[device]\n", 1)
        .split("[[device]]\nname = \"module_2\"")
        .next()
        .expect("module 1")
        .to_owned()
        + &TWO[TWO.find("[[signal]]").expect("signals")..]
            .replace("device = \"module_1\"\n", "")
            .replace("device = \"module_2\"\n", "")
            .replace(
                "address = 0\ntype = \"u16\"\naccess = \"read\"\n\n[[signal]]\nname = \"d\"",
                "address = 4\ntype = \"u16\"\naccess = \"read\"\n\n[[signal]]\nname = \"d\"",
            )
            .replace(
                "name = \"d\"\ntable = \"holding_register\"\naddress = 2",
                "name = \"d\"\ntable = \"holding_register\"\naddress = 6",
            );
    let map = IoMap::parse("one.toml", &one, &[]).unwrap_or_else(|e| panic!("{e}\n{one}"));
    assert_eq!(map.devices().len(), 1);
    assert_eq!(map.device().name, DEFAULT_DEVICE_NAME);
    // The single device may name itself; a signal may name it.
    let named = one
        .replacen("[device]\n", "[device]\nname = \"plc\"\n", 1)
        .replacen("name = \"a\"\n", "name = \"a\"\ndevice = \"plc\"\n", 1);
    let map = IoMap::parse("one.toml", &named, &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(map.device().name, "plc");
}

/// The 1-based line of the `n`-th (1-based) line equal to `line`.
fn nth_line(text: &str, line: &str, n: usize) -> usize {
    text.lines()
        .enumerate()
        .filter(|(_, l)| *l == line)
        .nth(n - 1)
        .map(|(i, _)| i + 1)
        .unwrap_or_else(|| panic!("{line:?} #{n} not in the text"))
}

#[test]
fn device_mistakes_are_named_with_their_line_and_key() {
    // (edited text, the expected errors as (line of, message)).
    let no_device = TWO.replacen("device = \"module_2\"\n", "", 1);
    let unknown = TWO.replacen("device = \"module_2\"", "device = \"module_3\"", 1);
    let duplicate = TWO.replacen("name = \"module_2\"", "name = \"module_1\"", 1);
    let unnamed = TWO.replacen("name = \"module_2\"\n", "", 1);
    let overlap = TWO.replacen(
        "device = \"module_1\"\ntable = \"holding_register\"\naddress = 2",
        "device = \"module_1\"\ntable = \"holding_register\"\naddress = 0",
        1,
    );
    let unknown_key = TWO.replacen("timeout_ms = 80\n", "timeout_ms = 80\nbaud = 9600\n", 1);
    let cases: Vec<(String, String)> = vec![
        (
            no_device.clone(),
            format!(
                "two.toml:{}: signal \"c\": key \"device\": required key is missing",
                nth_line(&no_device, "[[signal]]", 3)
            ),
        ),
        (
            unknown.clone(),
            format!(
                "two.toml:{}: signal \"c\": key \"device\": no device \"module_3\"; the map declares \"module_1\", \"module_2\"",
                nth_line(&unknown, "device = \"module_3\"", 1)
            ),
        ),
        (
            duplicate.clone(),
            format!(
                "two.toml:{}: device \"module_1\": key \"name\": duplicate device name; first defined at line 1{}",
                nth_line(&duplicate, "[[device]]", 2),
                // Its signals then name a device the map lacks, each reported.
                [("c", 34), ("d", 42), ("e", 50)]
                    .map(|(s, line)| format!("\ntwo.toml:{line}: signal \"{s}\": key \"device\": no device \"module_2\"; the map declares \"module_1\""))
                    .concat()
            ),
        ),
        (
            unnamed.clone(),
            format!(
                "two.toml:{}: device #2: key \"name\": required key is missing",
                nth_line(&unnamed, "[[device]]", 2)
            ),
        ),
        (
            overlap.clone(),
            format!(
                "two.toml:{}: signal \"b\": key \"address\": overlaps signal \"a\" (holding_register 0)",
                nth_line(&overlap, "address = 0", 2)
            ),
        ),
        (
            unknown_key.clone(),
            format!(
                "two.toml:{}: device #2: key \"baud\": unknown key; expected one of name, host, port, unit_id, timeout_ms, max_gap, reconnect_base_ms, reconnect_cap_ms",
                nth_line(&unknown_key, "baud = 9600", 1)
            ),
        ),
    ];
    for (text, want) in &cases {
        let Err(e) = IoMap::parse("two.toml", text, &[]) else {
            panic!("accepted; wanted {want}");
        };
        assert_eq!(&e.to_string(), want);
    }
}
