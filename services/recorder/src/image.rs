//! Camera frames as `sensor_msgs/msg/Image` (with `std_msgs/Header` and
//! `builtin_interfaces/Time`), CDR-encoded by hand: two strings and a `uint8` sequence are
//! all it needs beyond the fixed fields. Encoding `rgb8`, so Foxglove's Image panel shows it.

use crate::msgs::{CDR_HEADER, SEPARATOR};

/// The schema name.
pub const SCHEMA_NAME: &str = "sensor_msgs/msg/Image";

/// The `frame_id` of every camera frame.
pub const FRAME_ID: &str = "camera";

/// The pixel encoding.
pub const ENCODING: &str = "rgb8";

/// The full schema text, as ROS 2 writes it.
pub fn schema_text() -> String {
    format!(
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n\
         {SEPARATOR}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
         {SEPARATOR}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
    )
}

fn align(out: &mut Vec<u8>, to: usize) {
    let rel = out.len() - CDR_HEADER.len();
    out.resize(out.len() + (rel.next_multiple_of(to) - rel), 0);
}

fn put_u32(out: &mut Vec<u8>, v: u32) {
    align(out, 4);
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_string(out: &mut Vec<u8>, s: &str) {
    put_u32(out, s.len() as u32 + 1);
    out.extend_from_slice(s.as_bytes());
    out.push(0);
}

/// One RGB8 frame.
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
    /// Its capture time (`CLOCK_MONOTONIC` ns): the header's stamp.
    pub stamp_ns: u64,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Bytes per row.
    pub step: u32,
    /// The pixels, `height * step` bytes.
    pub pixels: &'a [u8],
}

/// Writes `frame` as an Image message into `out` (cleared first; its capacity is reused).
pub fn encode_into(frame: &Frame<'_>, out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&CDR_HEADER);
    let sec = (frame.stamp_ns / 1_000_000_000) as i32;
    let nanosec = (frame.stamp_ns % 1_000_000_000) as u32;
    put_u32(out, sec as u32);
    put_u32(out, nanosec);
    put_string(out, FRAME_ID);
    put_u32(out, frame.height);
    put_u32(out, frame.width);
    put_string(out, ENCODING);
    out.push(0); // is_bigendian
    put_u32(out, frame.step);
    put_u32(out, frame.pixels.len() as u32);
    out.extend_from_slice(frame.pixels);
}

/// The fields of an Image message, read back (for tests and tools).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Decoded {
    /// The stamp, ns.
    pub stamp_ns: u64,
    /// `frame_id`.
    pub frame_id: String,
    /// Height.
    pub height: u32,
    /// Width.
    pub width: u32,
    /// `encoding`.
    pub encoding: String,
    /// `step`.
    pub step: u32,
    /// The pixels.
    pub data: Vec<u8>,
}

/// Reads an Image message written by [`encode_into`]; `None` if it is not one.
pub fn decode(data: &[u8]) -> Option<Decoded> {
    if data.get(..4)? != CDR_HEADER {
        return None;
    }
    let body = &data[4..];
    let mut at = 0usize;
    let u32_at = |at: &mut usize| -> Option<u32> {
        *at = at.next_multiple_of(4);
        let v = u32::from_le_bytes(body.get(*at..*at + 4)?.try_into().ok()?);
        *at += 4;
        Some(v)
    };
    let string_at = |at: &mut usize| -> Option<String> {
        let n = u32_at(at)? as usize;
        let s = body.get(*at..*at + n.checked_sub(1)?)?;
        *at += n;
        String::from_utf8(s.to_vec()).ok()
    };
    let sec = u32_at(&mut at)?;
    let nanosec = u32_at(&mut at)?;
    let frame_id = string_at(&mut at)?;
    let height = u32_at(&mut at)?;
    let width = u32_at(&mut at)?;
    let encoding = string_at(&mut at)?;
    at += 1;
    let step = u32_at(&mut at)?;
    let n = u32_at(&mut at)? as usize;
    let pixels = body.get(at..at + n)?;
    (at + n == body.len()).then(|| Decoded {
        stamp_ns: u64::from(sec) * 1_000_000_000 + u64::from(nanosec),
        frame_id,
        height,
        width,
        encoding,
        step,
        data: pixels.to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_image_is_laid_out_as_cdr_and_reads_back() {
        let pixels: Vec<u8> = (0..2 * 3 * 3).map(|i| i as u8).collect();
        let f = Frame {
            stamp_ns: 12_345_678_901,
            width: 3,
            height: 2,
            step: 9,
            pixels: &pixels,
        };
        let mut out = Vec::new();
        encode_into(&f, &mut out);
        // header, sec, nanosec, "camera\0" (4 + 7), pad 1, height, width, "rgb8\0" (4 + 5),
        // is_bigendian, pad 2, step, length, pixels
        assert_eq!(out.len(), 4 + 8 + 11 + 1 + 8 + 9 + 1 + 2 + 4 + 4 + 18);
        assert_eq!(&out[4..8], &12u32.to_le_bytes());
        assert_eq!(&out[8..12], &345_678_901u32.to_le_bytes());
        let d = decode(&out).unwrap();
        assert_eq!(d.stamp_ns, f.stamp_ns);
        assert_eq!(
            (d.frame_id.as_str(), d.encoding.as_str()),
            ("camera", "rgb8")
        );
        assert_eq!((d.width, d.height, d.step), (3, 2, 9));
        assert_eq!(d.data, pixels);
        assert!(schema_text().contains("MSG: builtin_interfaces/Time\nint32 sec\n"));
    }
}
