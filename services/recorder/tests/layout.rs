//! Proof that each recorded message's CDR data is its struct's bytes: each schema is parsed,
//! the CDR offset and size of every field computed (XCDR1 alignment), and compared with
//! `offset_of!` and `size_of` of the Rust struct; a nested type's fields lie inside its
//! parent exactly as in its own schema, so every primitive at every depth is where the
//! struct has it.

use core::mem::{offset_of, size_of, size_of_val};

use recorder::msgs::{def_by_schema_name, Message, TypeDef, ALL_DEFS, PACKAGE};
use recorder::schema::{parse, FieldType, Layout};
use shared_types::*;

/// `(schema field name, offset, size)` of each field of a Rust struct, in order; a leading
/// `_` is dropped (`_reserved` is `reserved` in ROS).
macro_rules! rust_fields {
    ($t:ty { $($f:ident),* $(,)? }) => {{
        let v = <$t>::default();
        (
            <$t as Message>::DEF,
            size_of::<$t>(),
            vec![$((
                stringify!($f).trim_start_matches('_').to_string(),
                offset_of!($t, $f),
                size_of_val(&v.$f),
            )),*],
        )
    }};
}

type Table = (&'static TypeDef, usize, Vec<(String, usize, usize)>);

fn tables() -> Vec<Table> {
    vec![
        rust_fields!(HopStamp {
            frame_no,
            capture_ns,
            recv_ns,
            publish_ns
        }),
        rust_fields!(DetectedRobot {
            x_mm,
            y_mm,
            heading_rad,
            vx_mm_s,
            vy_mm_s,
            omega_rad_s,
            id,
            valid,
            frames_unseen,
            _reserved
        }),
        rust_fields!(DetectedBall {
            x_mm,
            y_mm,
            vx_mm_s,
            vy_mm_s,
            valid,
            frames_unseen,
            _reserved
        }),
        rust_fields!(Detections {
            stamp,
            ball,
            ours,
            theirs,
            calibrated,
            _reserved
        }),
        rust_fields!(WheelCommand {
            left_mm_s,
            right_mm_s,
            role,
            active,
            _reserved
        }),
        rust_fields!(TeamCommand {
            stamp,
            robots,
            formation,
            defender_position,
            attacker,
            _reserved
        }),
        rust_fields!(RobotCommand {
            stamp,
            left_mm_s,
            right_mm_s,
            robot_id,
            mode,
            role,
            _reserved
        }),
        rust_fields!(LinkStatus {
            t_ns,
            frames_sent,
            bytes_sent,
            connects,
            failures,
            session_id,
            last_frame_no,
            robot_id,
            state,
            _reserved
        }),
        rust_fields!(ControlStatus {
            t_ns,
            ticks,
            takeovers,
            stale_dropped,
            mode,
            ready,
            in_play_mask,
            link_up_mask,
            estop_latched,
            _reserved
        }),
        rust_fields!(GameState {
            t_ns,
            match_clock_ms,
            score_us,
            score_them,
            free_balls,
            phase,
            kickoff_team,
            _reserved
        }),
        rust_fields!(TruthRobot {
            x_mm,
            y_mm,
            heading_rad,
            left_mm_s,
            right_mm_s,
            left_ref_mm_s,
            right_ref_mm_s,
            command_frame_no
        }),
        rust_fields!(TruthBall {
            x_mm,
            y_mm,
            vx_mm_s,
            vy_mm_s
        }),
        rust_fields!(GroundTruth {
            frame_no,
            capture_ns,
            sim_time_ns,
            ball,
            ours,
            theirs,
            team_size,
            command,
            _reserved
        }),
        rust_fields!(FirmwareCounters {
            accepted,
            rejected_corrupt,
            rejected_foreign,
            rejected_stale,
            garbage_bytes,
            watchdog_stops,
            ttl_stops,
            sessions,
            last_frame_no
        }),
        rust_fields!(SimTelemetry {
            t_ns,
            physics_steps,
            physics_overruns,
            frames_rendered,
            safety_violations,
            firmware,
            stale_drive_max_us,
            frames_dropped
        }),
        rust_fields!(EStop {
            t_ns,
            pid,
            _reserved
        }),
        rust_fields!(InputUse { id, taken, skipped }),
        rust_fields!(StageInputs {
            seq,
            started_ns,
            wake_ns,
            clock_ns,
            tick_ns,
            tick_late_ns,
            main,
            sent,
            flags,
            inputs,
            clock_readings,
            _reserved,
            side
        }),
    ]
}

fn layout(def: &TypeDef) -> Layout {
    Layout::new(&def.schema_name(), &def.schema_text())
        .unwrap_or_else(|e| panic!("{}: {e}", def.name))
}

#[test]
fn every_field_is_at_its_struct_offset_and_every_message_is_its_struct_size() {
    let tables = tables();
    assert_eq!(tables.len(), ALL_DEFS.len(), "a table per type definition");
    for (def, size, rust) in tables {
        let l = layout(def);
        let cdr: Vec<(String, usize, usize)> = l
            .fields
            .iter()
            .map(|s| (s.name.clone(), s.offset, s.size))
            .collect();
        assert_eq!(
            cdr, rust,
            "{}: CDR (name, offset, size) against the struct's",
            def.name
        );
        assert_eq!(l.size, size, "{}: CDR size against size_of", def.name);
    }
}

#[test]
fn a_nested_type_lies_in_its_parent_as_in_its_own_schema() {
    let mut checked = 0;
    for def in ALL_DEFS {
        let text = def.schema_text();
        let schema = parse(&def.schema_name(), &text).unwrap();
        let l = layout(def);
        for (field, span) in schema.main.fields.iter().zip(&l.fields) {
            let FieldType::Nested(name) = &field.ty else {
                continue;
            };
            let (pkg, ty) = name.split_once('/').unwrap();
            assert_eq!(pkg, PACKAGE);
            let inner_def = def_by_schema_name(&format!("{PACKAGE}/msg/{ty}")).unwrap();
            let inner = layout(inner_def);
            let n = field.array.unwrap_or(1);
            assert_eq!(span.size, n * inner.size, "{}.{}", def.name, field.name);
            let mut expected = Vec::new();
            for k in 0..n {
                let prefix = match field.array {
                    Some(_) => format!("{}[{k}].", field.name),
                    None => format!("{}.", field.name),
                };
                for leaf in &inner.leaves {
                    expected.push((
                        format!("{prefix}{}", leaf.path),
                        span.offset + k * inner.size + leaf.offset,
                    ));
                }
            }
            let got: Vec<(String, usize)> = l
                .leaves
                .iter()
                .filter(|x| x.offset >= span.offset && x.offset < span.offset + span.size)
                .map(|x| (x.path.clone(), x.offset))
                .collect();
            assert_eq!(got, expected, "{}.{}", def.name, field.name);
            checked += 1;
        }
    }
    assert!(checked >= 12, "{checked} nested fields checked");
}

#[test]
fn field_names_are_valid_ros2_names() {
    for def in ALL_DEFS {
        let text = def.schema_text();
        let schema = parse(&def.schema_name(), &text).unwrap();
        for m in std::iter::once(&schema.main).chain(&schema.nested) {
            for f in &m.fields {
                let n = &f.name;
                let ok = n.starts_with(|c: char| c.is_ascii_lowercase())
                    && n.chars()
                        .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
                    && !n.contains("__")
                    && !n.ends_with('_');
                assert!(ok, "{}: field {n:?}", m.name);
            }
        }
    }
}
