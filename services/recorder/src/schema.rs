//! A small parser of ROS 2 message definitions (`ros2msg`: primitive types, fixed arrays
//! `T[N]`, nested types appended after the `====…` separator and `MSG: pkg/Type`), the CDR
//! layout it implies (XCDR1: every primitive aligned to its size, relative to the data
//! after the encapsulation header), and [`first_difference`], which names the first field in
//! which two messages of one layout differ.
//!
//! It reads only what a fixed-size message needs; strings, sequences, bounded arrays and
//! constants' values are refused (constants are skipped). The recorder's own schemas are its
//! input ([`crate::msgs`]); a replay builds the layout from the schema a recording holds.

use core::fmt;

use crate::msgs::CDR_HEADER;

/// A primitive type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prim {
    /// `bool`, one byte.
    Bool,
    /// `byte` (an octet).
    Byte,
    /// `char` (an octet in ROS 2).
    Char,
    /// `int8`.
    I8,
    /// `uint8`.
    U8,
    /// `int16`.
    I16,
    /// `uint16`.
    U16,
    /// `int32`.
    I32,
    /// `uint32`.
    U32,
    /// `int64`.
    I64,
    /// `uint64`.
    U64,
    /// `float32`.
    F32,
    /// `float64`.
    F64,
}

impl Prim {
    /// The primitive named `name` in ros2msg, if it is one.
    pub fn parse(name: &str) -> Option<Prim> {
        Some(match name {
            "bool" => Prim::Bool,
            "byte" => Prim::Byte,
            "char" => Prim::Char,
            "int8" => Prim::I8,
            "uint8" => Prim::U8,
            "int16" => Prim::I16,
            "uint16" => Prim::U16,
            "int32" => Prim::I32,
            "uint32" => Prim::U32,
            "int64" => Prim::I64,
            "uint64" => Prim::U64,
            "float32" => Prim::F32,
            "float64" => Prim::F64,
            _ => return None,
        })
    }

    /// Its size in bytes, which is also its CDR alignment.
    pub fn size(self) -> usize {
        match self {
            Prim::Bool | Prim::Byte | Prim::Char | Prim::I8 | Prim::U8 => 1,
            Prim::I16 | Prim::U16 => 2,
            Prim::I32 | Prim::U32 | Prim::F32 => 4,
            Prim::I64 | Prim::U64 | Prim::F64 => 8,
        }
    }

    /// The value in `b` (little endian, `b.len() == self.size()`), as text. A float also
    /// shows its bits when `with_bits`.
    pub fn format(self, b: &[u8], with_bits: bool) -> String {
        let le = |n: usize| {
            let mut a = [0u8; 8];
            a[..n].copy_from_slice(&b[..n]);
            u64::from_le_bytes(a)
        };
        match self {
            Prim::Bool => match b[0] {
                0 => "false".into(),
                1 => "true".into(),
                v => format!("{v} (not a bool)"),
            },
            Prim::Byte | Prim::Char | Prim::U8 => b[0].to_string(),
            Prim::I8 => (b[0] as i8).to_string(),
            Prim::U16 => (le(2) as u16).to_string(),
            Prim::I16 => (le(2) as u16 as i16).to_string(),
            Prim::U32 => (le(4) as u32).to_string(),
            Prim::I32 => (le(4) as u32 as i32).to_string(),
            Prim::U64 => le(8).to_string(),
            Prim::I64 => (le(8) as i64).to_string(),
            Prim::F32 => {
                let bits = le(4) as u32;
                let v = f32::from_bits(bits);
                if with_bits {
                    format!("{v} (bits 0x{bits:08x})")
                } else {
                    v.to_string()
                }
            }
            Prim::F64 => {
                let bits = le(8);
                let v = f64::from_bits(bits);
                if with_bits {
                    format!("{v} (bits 0x{bits:016x})")
                } else {
                    v.to_string()
                }
            }
        }
    }
}

/// A field's type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FieldType {
    /// A primitive.
    Prim(Prim),
    /// A nested message, by its full name `pkg/Type`.
    Nested(String),
}

/// One field of a message definition.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// Its name.
    pub name: String,
    /// Its type.
    pub ty: FieldType,
    /// `Some(n)` for a fixed array `T[n]`.
    pub array: Option<usize>,
}

/// One message definition.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MsgDef {
    /// `pkg/Type`.
    pub name: String,
    /// Its fields, in order.
    pub fields: Vec<Field>,
}

/// A parsed schema: the message and the definitions appended to it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Schema {
    /// The message itself.
    pub main: MsgDef,
    /// The nested definitions, in the order of the text.
    pub nested: Vec<MsgDef>,
}

/// A schema that cannot be read or laid out: the line and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("schema {schema}: {what}")]
pub struct SchemaError {
    /// The schema's name.
    pub schema: String,
    /// What is wrong, with the line if there is one.
    pub what: String,
}

/// `pkg/Type` of a type reference `r` in a definition of package `pkg`: `Type`,
/// `pkg/Type` and `pkg/msg/Type` all name `pkg/Type`.
fn full_name(pkg: &str, r: &str) -> String {
    let parts: Vec<&str> = r.split('/').collect();
    match parts.as_slice() {
        [t] => format!("{pkg}/{t}"),
        [p, t] | [p, "msg", t] => format!("{p}/{t}"),
        _ => r.to_string(),
    }
}

/// Parses the full text of the schema `schema_name` (`soccer_msgs/msg/Detections`).
pub fn parse(schema_name: &str, text: &str) -> Result<Schema, SchemaError> {
    let err = |what: String| SchemaError {
        schema: schema_name.to_string(),
        what,
    };
    let main_name = full_name("", schema_name);
    let main_pkg = main_name.split('/').next().unwrap_or("").to_string();
    let mut defs = vec![MsgDef {
        name: main_name,
        fields: Vec::new(),
    }];
    let mut pkg = main_pkg;
    let mut after_separator = false;
    for (n, raw) in text.lines().enumerate() {
        let line_no = n + 1;
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        if line.len() >= 3 && line.chars().all(|c| c == '=') {
            after_separator = true;
            continue;
        }
        if after_separator {
            let name = line
                .strip_prefix("MSG:")
                .ok_or_else(|| err(format!("line {line_no}: `MSG: pkg/Type` expected after the separator, found {line:?}")))?
                .trim();
            let full = full_name("", name);
            pkg = full.split('/').next().unwrap_or("").to_string();
            defs.push(MsgDef {
                name: full,
                fields: Vec::new(),
            });
            after_separator = false;
            continue;
        }
        let mut words = line.split_whitespace();
        let (Some(ty), Some(name)) = (words.next(), words.next()) else {
            return Err(err(format!(
                "line {line_no}: `type name` expected, found {line:?}"
            )));
        };
        if name.contains('=') || words.clone().next().is_some_and(|w| w.starts_with('=')) {
            // A constant (`uint8 MODE=1`): no bytes in the message.
            continue;
        }
        if words.next().is_some() {
            return Err(err(format!(
                "line {line_no}: default values are not read: {line:?}"
            )));
        }
        let (base, array) = match ty.split_once('[') {
            None => (ty, None),
            Some((base, rest)) => {
                let n = rest.strip_suffix(']').and_then(|n| n.parse::<usize>().ok());
                match n {
                    Some(n) => (base, Some(n)),
                    None => {
                        return Err(err(format!(
                            "line {line_no}: only fixed arrays T[N] are read, not {ty:?}"
                        )))
                    }
                }
            }
        };
        let ty = match Prim::parse(base) {
            Some(p) => FieldType::Prim(p),
            None if base == "string" || base == "wstring" || base.contains('<') => {
                return Err(err(format!(
                    "line {line_no}: {base:?} has no fixed size and is not read"
                )))
            }
            None => FieldType::Nested(full_name(&pkg, base)),
        };
        if let Some(def) = defs.last_mut() {
            def.fields.push(Field {
                name: name.to_string(),
                ty,
                array,
            });
        }
    }
    let main = defs.remove(0);
    Ok(Schema { main, nested: defs })
}

/// One primitive value of a message: its path (`robots[2].left_mm_s`), CDR offset (after
/// the encapsulation header) and type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Leaf {
    /// The field path.
    pub path: String,
    /// Offset in the data after the CDR header.
    pub offset: usize,
    /// Its type.
    pub prim: Prim,
}

/// Where one top-level field lies.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Span {
    /// The field's name.
    pub name: String,
    /// Its offset after the CDR header.
    pub offset: usize,
    /// Its size in bytes.
    pub size: usize,
}

/// The CDR layout of a fixed-size message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    /// The schema's name.
    pub schema: String,
    /// Every primitive, in order.
    pub leaves: Vec<Leaf>,
    /// Every top-level field.
    pub fields: Vec<Span>,
    /// The message's size after the CDR header.
    pub size: usize,
}

impl Layout {
    /// The layout of the schema `schema_name` whose full text is `text`.
    pub fn new(schema_name: &str, text: &str) -> Result<Layout, SchemaError> {
        parse(schema_name, text)?.layout(schema_name)
    }

    /// The layout of one of the recorder's own schemas, by name.
    pub fn builtin(schema_name: &str) -> Option<Layout> {
        let def = crate::msgs::def_by_schema_name(schema_name)?;
        Layout::new(schema_name, &def.schema_text()).ok()
    }
}

impl Schema {
    /// The CDR layout of the message.
    pub fn layout(&self, schema_name: &str) -> Result<Layout, SchemaError> {
        let mut out = Layout {
            schema: schema_name.to_string(),
            leaves: Vec::new(),
            fields: Vec::new(),
            size: 0,
        };
        let mut offset = 0;
        for f in &self.main.fields {
            let first = out.leaves.len();
            self.lay_field(f, "", &mut offset, &mut out.leaves, 0)?;
            let start = out.leaves.get(first).map_or(offset, |l| l.offset);
            out.fields.push(Span {
                name: f.name.clone(),
                offset: start,
                size: offset - start,
            });
        }
        out.size = offset;
        Ok(out)
    }

    fn def(&self, name: &str) -> Result<&MsgDef, SchemaError> {
        self.nested
            .iter()
            .find(|d| d.name == name)
            .ok_or_else(|| SchemaError {
                schema: self.main.name.clone(),
                what: format!("type {name} is used but not defined"),
            })
    }

    fn lay_field(
        &self,
        f: &Field,
        prefix: &str,
        offset: &mut usize,
        leaves: &mut Vec<Leaf>,
        depth: usize,
    ) -> Result<(), SchemaError> {
        if depth > 32 {
            return Err(SchemaError {
                schema: self.main.name.clone(),
                what: format!("{prefix}{}: nested too deeply (a cycle?)", f.name),
            });
        }
        let n = f.array.unwrap_or(1);
        for i in 0..n {
            let path = match f.array {
                Some(_) => format!("{prefix}{}[{i}]", f.name),
                None => format!("{prefix}{}", f.name),
            };
            match &f.ty {
                FieldType::Prim(p) => {
                    *offset = offset.next_multiple_of(p.size());
                    leaves.push(Leaf {
                        path,
                        offset: *offset,
                        prim: *p,
                    });
                    *offset += p.size();
                }
                FieldType::Nested(name) => {
                    let def = self.def(name)?;
                    let inner = format!("{path}.");
                    for g in &def.fields {
                        self.lay_field(g, &inner, offset, leaves, depth + 1)?;
                    }
                }
            }
        }
        Ok(())
    }
}

/// The first field in which two messages differ, with both values as text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldDiff {
    /// The field's path (`robots[2].left_mm_s`), or `<cdr header>` / `<length>`.
    pub path: String,
    /// Its value in the first message.
    pub left: String,
    /// Its value in the second.
    pub right: String,
}

impl fmt::Display for FieldDiff {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {} vs {}", self.path, self.left, self.right)
    }
}

/// The first field of `layout` in which the message data `a` and `b` (CDR header included,
/// as a recording holds them) differ; `None` if they are equal. A float's value also shows
/// its bits when the two print alike (`-0` and `0` print apart, two NaNs do not).
pub fn first_difference(layout: &Layout, a: &[u8], b: &[u8]) -> Option<FieldDiff> {
    let h = CDR_HEADER.len();
    let head = |d: &[u8]| format!("{:02x?}", &d[..d.len().min(h)]);
    if head(a) != head(b) {
        return Some(FieldDiff {
            path: "<cdr header>".into(),
            left: head(a),
            right: head(b),
        });
    }
    let (ba, bb) = (a.get(h..).unwrap_or(&[]), b.get(h..).unwrap_or(&[]));
    for leaf in &layout.leaves {
        let range = leaf.offset..leaf.offset + leaf.prim.size();
        let (va, vb) = (ba.get(range.clone()), bb.get(range));
        if va == vb {
            continue;
        }
        let show = |v: Option<&[u8]>, bits: bool| match v {
            Some(v) => leaf.prim.format(v, bits),
            None => "<missing>".to_string(),
        };
        let (mut left, mut right) = (show(va, false), show(vb, false));
        if left == right {
            (left, right) = (show(va, true), show(vb, true));
        }
        return Some(FieldDiff {
            path: leaf.path.clone(),
            left,
            right,
        });
    }
    (a != b).then(|| FieldDiff {
        path: "<length>".into(),
        left: format!("{} bytes", a.len()),
        right: format!("{} bytes", b.len()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{encode, SEPARATOR};
    use shared_types::{RobotCommand, TeamCommand};

    #[test]
    fn offsets_follow_cdr_alignment_relative_to_the_data() {
        let text = format!(
            "uint8 a\nuint64 b # a comment\nuint8 K=3\npkg/Inner[2] c\nuint16 d\n{SEPARATOR}\nMSG: pkg/Inner\nuint8 x\nfloat32 y\n"
        );
        let l = Layout::new("pkg/msg/Outer", &text).unwrap();
        let at: Vec<(&str, usize)> = l
            .leaves
            .iter()
            .map(|x| (x.path.as_str(), x.offset))
            .collect();
        assert_eq!(
            at,
            [
                ("a", 0),
                ("b", 8),
                ("c[0].x", 16),
                ("c[0].y", 20),
                ("c[1].x", 24),
                ("c[1].y", 28),
                ("d", 32)
            ]
        );
        assert_eq!(l.size, 34);
        assert_eq!(
            l.fields
                .iter()
                .map(|s| (s.name.as_str(), s.offset, s.size))
                .collect::<Vec<_>>(),
            [("a", 0, 1), ("b", 8, 8), ("c", 16, 16), ("d", 32, 2)]
        );
    }

    #[test]
    fn what_has_no_fixed_size_is_refused_with_its_line() {
        let e = Layout::new("p/msg/M", "uint8 a\nstring s\n").unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
        assert!(Layout::new("p/msg/M", "uint8[] a\n").is_err());
        assert!(Layout::new("p/msg/M", "p/Missing m\n")
            .unwrap_err()
            .what
            .contains("not defined"));
    }

    #[test]
    fn the_first_difference_names_the_field_and_both_values() {
        let l = Layout::builtin("soccer_msgs/msg/TeamCommand").unwrap();
        let a = TeamCommand::default();
        let mut b = a;
        b.robots[2].left_mm_s = 12.5;
        b.attacker = 4;
        let d = first_difference(&l, &encode(&a), &encode(&b)).unwrap();
        assert_eq!(d.path, "robots[2].left_mm_s");
        assert_eq!((d.left.as_str(), d.right.as_str()), ("0", "12.5"));
        assert_eq!(first_difference(&l, &encode(&a), &encode(&a)), None);
        b = a;
        b._reserved[8] = 1;
        let d = first_difference(&l, &encode(&a), &encode(&b)).unwrap();
        assert_eq!(d.path, "reserved[8]");
    }

    #[test]
    fn floats_that_print_alike_show_their_bits() {
        let l = Layout::builtin("soccer_msgs/msg/RobotCommand").unwrap();
        let mut a = RobotCommand::default();
        let mut b = a;
        a.right_mm_s = f32::NAN;
        b.right_mm_s = f32::from_bits(f32::NAN.to_bits() | 1);
        let d = first_difference(&l, &encode(&a), &encode(&b)).unwrap();
        assert_eq!(d.path, "right_mm_s");
        assert_eq!(d.left, "NaN (bits 0x7fc00000)");
        assert_eq!(d.right, "NaN (bits 0x7fc00001)");
        b = a;
        a.left_mm_s = 0.0;
        b.left_mm_s = -0.0;
        let d = first_difference(&l, &encode(&a), &encode(&b)).unwrap();
        assert_eq!((d.left.as_str(), d.right.as_str()), ("0", "-0"));
    }

    #[test]
    fn a_short_message_or_another_header_is_named_as_such() {
        let l = Layout::builtin("soccer_msgs/msg/RobotCommand").unwrap();
        let a = encode(&RobotCommand::default());
        let d = first_difference(&l, &a, &a[..40]).unwrap();
        assert_eq!(
            (d.path.as_str(), d.right.as_str()),
            ("right_mm_s", "<missing>")
        );
        let mut b = a.clone();
        b[1] = 0;
        assert_eq!(first_difference(&l, &a, &b).unwrap().path, "<cdr header>");
        let mut c = a.clone();
        c.push(0);
        assert_eq!(first_difference(&l, &a, &c).unwrap().path, "<length>");
    }
}
