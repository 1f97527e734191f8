//! The repository's `io_map.toml` as text, and one signal's block of it edited, for the tests
//! that change a single signal of the shipped map. Include with
//! `#[path = "support/shipped_map.rs"] mod shipped_map;`. Panics when the file or the signal
//! is missing (the tests' own data).

/// The text of the shipped `io_map.toml`.
pub fn default_map_text() -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../io_map.toml");
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The shipped map with `name`'s block edited by `edit`.
pub fn with_signal(name: &str, edit: impl Fn(&str) -> String) -> String {
    let text = default_map_text();
    let start = text.find(&format!("name = \"{name}\"")).expect(name);
    let end = start + text[start..].find("[[signal]]").expect("a next signal");
    format!(
        "{}{}{}",
        &text[..start],
        edit(&text[start..end]),
        &text[end..]
    )
}
