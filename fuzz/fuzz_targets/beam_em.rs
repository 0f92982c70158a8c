//! cargo-fuzz target of `checks/beam_em.rs` (what is checked is said there).
#![no_main]

include!("../checks/beam_em.rs");

libfuzzer_sys::fuzz_target!(|data: &[u8]| check(data));
