#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| spheroid_fuzz::config(data));
