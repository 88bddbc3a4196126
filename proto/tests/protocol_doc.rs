//! `docs/protocol.md` cannot drift from the code: its layout tables
//! (`### Type (size N, align A)` followed by `| field | offset | size | type
//! | ... |` rows) are compared with `size_of`, `align_of`, `offset_of!` and
//! the field types of the real types; its constant tables (`| \`name\` |
//! value | ... |`) with the constants; its QoS table with services created
//! through `proto::builders`.

use std::collections::BTreeMap;

use iceoryx2::prelude::*;
use sphaptic_proto::*;

fn document() -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/protocol.md");
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The cells of a Markdown table row, trimmed; `None` if `line` is not a row
/// or is a header separator.
fn cells(line: &str) -> Option<Vec<String>> {
    let line = line.trim();
    if !line.starts_with('|') || line.starts_with("|---") {
        return None;
    }
    let inner = line.trim_start_matches('|').trim_end_matches('|');
    Some(inner.split('|').map(|c| c.trim().to_owned()).collect())
}

fn unquote(cell: &str) -> &str {
    cell.trim_matches('`')
}

/// One documented field: (offset, size, type).
type Fields = BTreeMap<String, (usize, usize, String)>;

/// One documented type: size, alignment and fields (in document order).
#[derive(Debug)]
struct DocType {
    size: usize,
    align: usize,
    order: Vec<String>,
    fields: Fields,
}

/// Every `### Name (size N, align A)` section's field table.
fn documented_types(doc: &str) -> BTreeMap<String, DocType> {
    let mut out = BTreeMap::new();
    let mut current: Option<(String, DocType)> = None;
    let mut in_fields = false;
    for line in doc.lines() {
        if let Some(heading) = line.strip_prefix("### ") {
            if let Some((name, t)) = current.take() {
                out.insert(name, t);
            }
            in_fields = false;
            let Some((name, rest)) = heading.split_once(" (size ") else {
                continue;
            };
            let (size, align) = rest
                .trim_end_matches(')')
                .split_once(", align ")
                .unwrap_or_else(|| panic!("heading {heading:?}: want (size N, align A)"));
            current = Some((
                name.trim().to_owned(),
                DocType {
                    size: size.parse().unwrap(),
                    align: align.parse().unwrap(),
                    order: vec![],
                    fields: Fields::new(),
                },
            ));
            continue;
        }
        if line.starts_with("## ") {
            if let Some((name, t)) = current.take() {
                out.insert(name, t);
            }
            continue;
        }
        let Some((_, t)) = current.as_mut() else {
            continue;
        };
        let Some(row) = cells(line) else {
            // A separator row continues the table; anything else ends it.
            if !line.starts_with("|---") {
                in_fields = false;
            }
            continue;
        };
        if row.first().map(String::as_str) == Some("field") {
            assert_eq!(
                &row[..4],
                ["field", "offset", "size", "type"],
                "layout table header"
            );
            in_fields = true;
            continue;
        }
        if !in_fields {
            continue;
        }
        let name = unquote(&row[0]).to_owned();
        let offset = row[1]
            .parse()
            .unwrap_or_else(|_| panic!("offset of {name}"));
        let size = row[2].parse().unwrap_or_else(|_| panic!("size of {name}"));
        let ty = unquote(&row[3]).to_owned();
        t.order.push(name.clone());
        assert!(
            t.fields.insert(name.clone(), (offset, size, ty)).is_none(),
            "{name} listed twice"
        );
    }
    if let Some((name, t)) = current.take() {
        out.insert(name, t);
    }
    out
}

#[test]
fn layout_tables_match_the_types() {
    let documented = documented_types(&document());
    let real = sphaptic_proto::layout::wire_types();
    let mut seen = vec![];
    for t in &real {
        let (name, size, align) = (t.name, t.size, t.align);
        let doc = documented
            .get(name)
            .unwrap_or_else(|| panic!("docs/protocol.md has no `### {name} (size, align)` table"));
        assert_eq!(
            (doc.size, doc.align),
            (size, align),
            "{name}: documented (size, align) vs the type's"
        );
        let names: Vec<&str> = t.fields.iter().map(|f| f.name).collect();
        assert_eq!(
            doc.order, names,
            "{name}: documented fields vs the type's (in order)"
        );
        for f in &t.fields {
            assert_eq!(
                doc.fields[f.name],
                (f.offset, f.size, f.rust_type.clone()),
                "{name}::{}: documented (offset, size, type) vs the type's",
                f.name
            );
        }
        // No implicit padding: the listed fields tile the type, so a field
        // added to the type but not to this test changes `size` and fails.
        let mut end = 0;
        for f in &t.fields {
            assert_eq!(
                f.offset, end,
                "{name}::{} does not follow the previous field",
                f.name
            );
            end = f.offset + f.size;
        }
        assert_eq!(end, size, "{name}: fields do not end at the type's size");
        seen.push(name);
    }
    let extra: Vec<&String> = documented
        .keys()
        .filter(|k| !seen.contains(&k.as_str()))
        .collect();
    assert!(
        extra.is_empty(),
        "documented types this test does not know: {extra:?}"
    );
}

/// `1 << n`, `0x...` or decimal.
fn parse_value(cell: &str) -> Option<u64> {
    let cell = cell.trim();
    if let Some(bit) = cell.strip_prefix("1 << ") {
        return bit.parse::<u32>().ok().map(|b| 1u64 << b);
    }
    if let Some(hex) = cell.strip_prefix("0x") {
        return u64::from_str_radix(hex, 16).ok();
    }
    cell.parse().ok()
}

#[test]
fn constant_tables_match_the_constants() {
    let real: BTreeMap<&str, u64> = [
        ("PROTOCOL_VERSION", PROTOCOL_VERSION as u64),
        ("HELLO_MAGIC", HELLO_MAGIC as u64),
        ("NAME_LEN", NAME_LEN as u64),
        ("MAX_EFFECTS", MAX_EFFECTS as u64),
        ("MAX_STAGES", MAX_STAGES as u64),
        ("CONTROL_KEY_LEN", CONTROL_KEY_LEN as u64),
        ("CONTROL_VALUE_LEN", CONTROL_VALUE_LEN as u64),
        ("CONTROL_MESSAGE_LEN", CONTROL_MESSAGE_LEN as u64),
        (
            "service::MAX_INSTANCE_LEN",
            service::MAX_INSTANCE_LEN as u64,
        ),
        ("view::MAX_VIEW_PROBES", view::MAX_VIEW_PROBES as u64),
        ("view::MAX_VIEW_PARTS", view::MAX_VIEW_PARTS as u64),
        ("qos::MAX_CLIENTS", qos::MAX_CLIENTS as u64),
        ("qos::MAX_NODES", qos::MAX_NODES as u64),
        ("qos::POSE_BUFFER", qos::POSE_BUFFER as u64),
        ("qos::FORCE_BUFFER", qos::FORCE_BUFFER as u64),
        ("qos::STATUS_HISTORY", qos::STATUS_HISTORY as u64),
        ("qos::MAX_VIEWERS", qos::MAX_VIEWERS as u64),
        ("qos::VIEW_BUFFER", qos::VIEW_BUFFER as u64),
        ("pose_flags::HAS_VELOCITY", pose_flags::HAS_VELOCITY as u64),
        ("pose_flags::HAS_LIMITS", pose_flags::HAS_LIMITS as u64),
        ("force_flags::IN_CONTACT", force_flags::IN_CONTACT as u64),
        ("force_flags::CLAMPED", force_flags::CLAMPED as u64),
        ("force_flags::MODEL_STALE", force_flags::MODEL_STALE as u64),
        (
            "force_flags::SOLVER_BEHIND",
            force_flags::SOLVER_BEHIND as u64,
        ),
        ("force_flags::REJECTED", force_flags::REJECTED as u64),
        ("force_flags::PAUSED", force_flags::PAUSED as u64),
        ("force_flags::DIVERGED", force_flags::DIVERGED as u64),
        ("status_flags::PAUSED", status_flags::PAUSED as u64),
        (
            "status_flags::SOLVER_BEHIND",
            status_flags::SOLVER_BEHIND as u64,
        ),
        ("status_flags::DIVERGED", status_flags::DIVERGED as u64),
        ("ControlCommand::Reset", ControlCommand::Reset as u64),
        ("ControlCommand::Pause", ControlCommand::Pause as u64),
        ("ControlCommand::Resume", ControlCommand::Resume as u64),
        (
            "ControlCommand::SetParameter",
            ControlCommand::SetParameter as u64,
        ),
        ("control_status::OK", control_status::OK as u64),
        (
            "control_status::UNKNOWN_COMMAND",
            control_status::UNKNOWN_COMMAND as u64,
        ),
        ("control_status::REJECTED", control_status::REJECTED as u64),
        ("control_status::TIMEOUT", control_status::TIMEOUT as u64),
        ("view::part_kind::WALL", view::part_kind::WALL as u64),
        ("view::part_kind::BODY", view::part_kind::BODY as u64),
    ]
    .into_iter()
    .collect();
    // Flags and codes are documented unqualified by `view::` under their type.
    let canonical = |name: &str| match name {
        "part_kind::WALL" | "part_kind::BODY" => format!("view::{name}"),
        n => n.to_owned(),
    };
    let mut documented = BTreeMap::new();
    let mut in_constants = false;
    for line in document().lines() {
        let Some(row) = cells(line) else {
            if !line.starts_with("|---") {
                in_constants = false;
            }
            continue;
        };
        if row.first().map(String::as_str) == Some("constant") {
            assert_eq!(&row[..2], ["constant", "value"], "constant table header");
            in_constants = true;
            continue;
        }
        if !in_constants {
            continue;
        }
        let name = canonical(unquote(&row[0]));
        let value =
            parse_value(&row[1]).unwrap_or_else(|| panic!("{name}: value {:?} unreadable", row[1]));
        assert!(
            documented.insert(name.clone(), value).is_none(),
            "{name} documented twice"
        );
    }
    for (name, value) in &real {
        assert_eq!(
            documented.get(*name),
            Some(value),
            "{name}: documented value vs the constant"
        );
    }
    let unknown: Vec<&String> = documented
        .keys()
        .filter(|k| !real.contains_key(k.as_str()))
        .collect();
    assert!(
        unknown.is_empty(),
        "documented constants this test does not know: {unknown:?}"
    );
}

/// `(service, pattern)` → the numeric columns of the QoS table (`None` for `-`),
/// and the safe-overflow column.
type QosRow = (Vec<Option<usize>>, Option<bool>);

fn documented_qos(doc: &str) -> BTreeMap<(String, String), QosRow> {
    let mut out = BTreeMap::new();
    let mut in_table = false;
    for line in doc.lines() {
        let Some(row) = cells(line) else {
            if !line.starts_with("|---") {
                in_table = false;
            }
            continue;
        };
        if row.len() == 8 && row[0] == "service" && row[4] == "max nodes" {
            in_table = true;
            continue;
        }
        if !in_table {
            continue;
        }
        let numbers = row[2..7]
            .iter()
            .map(|c| (c != "-").then(|| c.parse().unwrap_or_else(|_| panic!("{c:?}"))))
            .collect();
        let overflow = match row[7].as_str() {
            "yes" => Some(true),
            "no" => Some(false),
            _ => None,
        };
        out.insert(
            (unquote(&row[0]).to_owned(), row[1].clone()),
            (numbers, overflow),
        );
    }
    out
}

#[test]
fn qos_table_matches_the_services_the_builders_create() {
    let documented = documented_qos(&document());
    let prefix = format!("sphdoc{}", std::process::id());
    let config = builders::iceoryx_config(Some(&prefix)).unwrap();
    let node = NodeBuilder::new()
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap();
    let instance = "protocol-doc";
    let pubsub = |c: &iceoryx2::service::static_config::publish_subscribe::StaticConfig| -> QosRow {
        (
            vec![
                Some(c.max_publishers()),
                Some(c.max_subscribers()),
                Some(c.max_nodes()),
                Some(c.subscriber_max_buffer_size()),
                Some(c.history_size()),
            ],
            Some(c.has_safe_overflow()),
        )
    };
    let event = |c: &iceoryx2::service::static_config::event::StaticConfig| -> QosRow {
        (
            vec![
                Some(c.max_notifiers()),
                Some(c.max_listeners()),
                Some(c.max_nodes()),
                None,
                None,
            ],
            None,
        )
    };
    let rr = |c: &iceoryx2::service::static_config::request_response::StaticConfig| -> QosRow {
        (
            vec![
                Some(c.max_clients()),
                Some(c.max_servers()),
                Some(c.max_nodes()),
                None,
                None,
            ],
            None,
        )
    };
    let pose = builders::pose(&node, instance).unwrap().create().unwrap();
    let force = builders::force(&node, instance).unwrap().create().unwrap();
    let status = builders::status(&node, instance).unwrap().create().unwrap();
    let view = builders::view(&node, instance).unwrap().create().unwrap();
    let view_mesh = builders::view_mesh(&node, instance)
        .unwrap()
        .create()
        .unwrap();
    let pose_event = builders::wakeup(&node, instance, service::POSE)
        .unwrap()
        .create()
        .unwrap();
    let force_event = builders::wakeup(&node, instance, service::FORCE)
        .unwrap()
        .create()
        .unwrap();
    let hello = builders::hello(&node, instance).unwrap().create().unwrap();
    let control = builders::control(&node, instance)
        .unwrap()
        .create()
        .unwrap();
    let ps = "publish-subscribe";
    let real: BTreeMap<(String, String), QosRow> = [
        ((service::POSE, ps), pubsub(pose.static_config())),
        ((service::FORCE, ps), pubsub(force.static_config())),
        ((service::STATUS, ps), pubsub(status.static_config())),
        ((service::VIEW, ps), pubsub(view.static_config())),
        ((service::VIEW_MESH, ps), pubsub(view_mesh.static_config())),
        ((service::POSE, "event"), event(pose_event.static_config())),
        (
            (service::FORCE, "event"),
            event(force_event.static_config()),
        ),
        (
            (service::HELLO, "request-response"),
            rr(hello.static_config()),
        ),
        (
            (service::CONTROL, "request-response"),
            rr(control.static_config()),
        ),
    ]
    .into_iter()
    .map(|((s, p), row)| ((s.to_owned(), p.to_owned()), row))
    .collect();
    assert_eq!(
        documented, real,
        "docs/protocol.md QoS table vs the built services"
    );
}
