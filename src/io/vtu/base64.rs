//! Base64 of the VTU binary blocks (RFC 4648, standard alphabet, padded).

fn val(c: u8) -> Option<u32> {
    Some(match c {
        b'A'..=b'Z' => (c - b'A') as u32,
        b'a'..=b'z' => (c - b'a') as u32 + 26,
        b'0'..=b'9' => (c - b'0') as u32 + 52,
        b'+' => 62,
        b'/' => 63,
        _ => return None,
    })
}

/// Decode whitespace-separated base64, restarting after each padded group;
/// stop once `want` bytes are decoded (or at the first `<` / end of input).
pub fn decode(s: &[u8], want: Option<usize>) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    let mut group = [0u8; 4];
    let mut n = 0usize;
    for &c in s {
        if want.is_some_and(|w| out.len() >= w) {
            break;
        }
        if c.is_ascii_whitespace() {
            continue;
        }
        if c == b'<' {
            break;
        }
        group[n] = c;
        n += 1;
        if n == 4 {
            n = 0;
            let pad = group.iter().rev().take_while(|&&x| x == b'=').count();
            if pad > 2 || group[..4 - pad].contains(&b'=') {
                return Err("invalid base64 padding".into());
            }
            let mut acc = 0u32;
            for &g in &group[..4 - pad] {
                acc = (acc << 6)
                    | val(g).ok_or_else(|| format!("invalid base64 character '{}'", g as char))?;
            }
            acc <<= 6 * pad as u32;
            let b = acc.to_be_bytes();
            out.extend_from_slice(&b[1..4 - pad]);
        }
    }
    if n != 0 && want.is_none_or(|w| out.len() < w) {
        return Err("base64 data ends inside a group".into());
    }
    if let Some(w) = want {
        if out.len() < w {
            return Err(format!("base64 data holds {} bytes, {w} needed", out.len()));
        }
        out.truncate(w);
    }
    Ok(out)
}
