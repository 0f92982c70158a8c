//! cargo-fuzz target of `checks/raycast.rs` (what is checked is said there).
#![no_main]

include!("../checks/raycast.rs");

libfuzzer_sys::fuzz_target!(|data: &[u8]| check(data));
