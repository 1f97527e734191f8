//! The io_map loader on arbitrary text: it returns a map or errors, never panics, and every
//! error names the file and a line within the text (0 only for errors without a line).
#![no_main]

use libfuzzer_sys::fuzz_target;
use runtime::io_map::IoMap;
use runtime::process::required_signals;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Err(errors) = IoMap::parse("fuzz.toml", text, required_signals(true)) {
        let lines = text.lines().count().max(1);
        for e in &errors.0 {
            let message = e.to_string();
            assert!(message.starts_with("fuzz.toml"), "{message}");
            assert!(e.line <= lines + 1, "{message}: line {} of {lines}", e.line);
        }
    }
});
