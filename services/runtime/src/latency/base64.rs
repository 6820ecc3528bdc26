//! A strict decoder of standard base64 (RFC 4648 §4 alphabet, `=` padding optional), enough
//! for the histogram payloads of an interval log. Reading only; the writer uses hdrhistogram's.

/// The value of one base64 digit, or `None` for any other byte.
fn digit(b: u8) -> Option<u32> {
    match b {
        b'A'..=b'Z' => Some(u32::from(b - b'A')),
        b'a'..=b'z' => Some(u32::from(b - b'a') + 26),
        b'0'..=b'9' => Some(u32::from(b - b'0') + 52),
        b'+' => Some(62),
        b'/' => Some(63),
        _ => None,
    }
}

/// Decodes `text` into `out` (cleared first). Returns `false` (and leaves `out` unspecified)
/// if `text` is not valid base64: a byte outside the alphabet, padding anywhere but at the
/// end, or a length that no encoding produces.
pub(crate) fn decode_into(text: &[u8], out: &mut Vec<u8>) -> bool {
    out.clear();
    let data = match text.iter().position(|&b| b == b'=') {
        Some(pad) => {
            let padding = &text[pad..];
            if padding.len() > 2
                || padding.iter().any(|&b| b != b'=')
                || !text.len().is_multiple_of(4)
            {
                return false;
            }
            &text[..pad]
        }
        None => text,
    };
    if data.len() % 4 == 1 {
        return false;
    }
    out.reserve(data.len() / 4 * 3 + 2);
    for chunk in data.chunks(4) {
        let mut acc: u32 = 0;
        for &b in chunk {
            match digit(b) {
                Some(d) => acc = (acc << 6) | d,
                None => return false,
            }
        }
        match chunk.len() {
            4 => out.extend_from_slice(&[(acc >> 16) as u8, (acc >> 8) as u8, acc as u8]),
            3 => {
                // 18 bits: two bytes and two zero bits.
                if acc & 0b11 != 0 {
                    return false;
                }
                out.extend_from_slice(&[(acc >> 10) as u8, (acc >> 2) as u8]);
            }
            2 => {
                // 12 bits: one byte and four zero bits.
                if acc & 0b1111 != 0 {
                    return false;
                }
                out.push((acc >> 4) as u8);
            }
            _ => return false,
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(s: &str) -> Option<Vec<u8>> {
        let mut out = Vec::new();
        decode_into(s.as_bytes(), &mut out).then_some(out)
    }

    #[test]
    fn decodes_rfc4648_vectors() {
        let cases = [
            ("", ""),
            ("Zg==", "f"),
            ("Zm8=", "fo"),
            ("Zm9v", "foo"),
            ("Zm9vYg==", "foob"),
            ("Zm9vYmE=", "fooba"),
            ("Zm9vYmFy", "foobar"),
            ("Zm9vYg", "foob"),
        ];
        for (enc, dec) in cases {
            assert_eq!(decode(enc).as_deref(), Some(dec.as_bytes()), "{enc}");
        }
        assert_eq!(decode("+/+/").unwrap(), vec![0xfb, 0xff, 0xbf]);
    }

    #[test]
    fn rejects_invalid() {
        for bad in [
            "Z", "Zg=", "Zg=a", "Z===", "Zm9v!", "Zh==", "Zm9=", "Zm 9v", "Zm9vY",
        ] {
            assert_eq!(decode(bad), None, "{bad}");
        }
    }
}
