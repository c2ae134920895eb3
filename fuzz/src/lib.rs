//! The properties the fuzz targets check, shared by the libFuzzer binaries
//! (`fuzz_targets/`) and the stable random-mutation test (`tests/`).
//!
//! Every reader must return `Ok` or an error for any input, never panic,
//! hang or allocate without bound; what it accepts must survive a write and
//! read round trip unchanged.
#![forbid(unsafe_code)]

use std::path::Path;

/// `.vt3d` text: parse; an accepted mesh writes and re-reads to the same text.
pub fn vt3d(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let p = Path::new("fuzz.vt3d");
    if let Ok(m) = spheroid::io::vt3d::parse(text, p) {
        let out = spheroid::io::vt3d::to_string(&m);
        let back = spheroid::io::vt3d::parse(&out, p).expect("a written mesh reads back");
        assert_eq!(spheroid::io::vt3d::to_string(&back), out);
    }
}

/// `.vtu` bytes: parse and validate; an accepted mesh converts to `.vt3d` and back.
pub fn vtu(data: &[u8]) {
    let p = Path::new("fuzz.vtu");
    let opts = Some(spheroid::mesh::ValidateOptions::default());
    if let Ok((m, _)) = spheroid::io::vtu::parse_with(data, p, opts) {
        let text = spheroid::io::vt3d::to_string(&m);
        spheroid::io::vt3d::parse(&text, Path::new("fuzz.vt3d")).expect("vt3d of a valid mesh");
    }
}

/// Configuration TOML: an accepted configuration writes and re-reads equal.
pub fn config(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    use spheroid::io::config::Config;
    if let Ok(c) = Config::from_toml_str(text, "fuzz.toml") {
        let back = Config::from_toml_str(&c.to_toml_string(), "resolved").expect("resolved config");
        assert_eq!(back, c);
    }
}

/// Checkpoint payloads: decoding never panics. The input is the CBOR payload;
/// it gets a correct header (length and checksum), so the fuzzer reaches the
/// decoder instead of the checksum test. Raw bytes are tried as a whole file too.
pub fn checkpoint(data: &[u8]) {
    use spheroid::io::checkpoint::decode;
    use spheroid::run::RunState;
    let p = Path::new("fuzz.cbor");
    let _ = decode::<RunState>(data, p);
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in data {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    let mut file = b"SPHEROID-CKPT-1\n".to_vec();
    file.extend_from_slice(&(data.len() as u64).to_le_bytes());
    file.extend_from_slice(&h.to_le_bytes());
    file.extend_from_slice(data);
    let _ = decode::<RunState>(&file, p);
}
