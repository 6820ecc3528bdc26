//! A strict decoder of standard base64 (RFC 4648 §4 alphabet, `=` padding optional), enough
//! for the histogram payloads of an interval log: the `base64` crate (the version hdrhistogram
//! already links), with the rules below. Reading only; the writer uses hdrhistogram's.

use ::base64::engine::general_purpose::{STANDARD, STANDARD_NO_PAD};
use ::base64::Engine as _;

/// Decodes `text` into `out` (cleared first). Returns `false` (and leaves `out` unspecified)
/// if `text` is not valid base64: a byte outside the alphabet, padding anywhere but at the
/// end, or a length that no encoding produces. Padding is optional, but present padding must
/// be canonical (the text a multiple of four long), and the unused low bits of the last digit
/// must be zero.
pub(crate) fn decode_into(text: &[u8], out: &mut Vec<u8>) -> bool {
    out.clear();
    // `STANDARD` requires canonical padding and `STANDARD_NO_PAD` forbids it; both reject
    // non-zero trailing bits. Which one applies depends on whether the text is padded.
    let engine = if text.contains(&b'=') {
        &STANDARD
    } else {
        &STANDARD_NO_PAD
    };
    engine.decode_vec(text, out).is_ok()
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
