//! The byte layout of every payload a UAV process reads or writes, taken
//! from the Rust types themselves (`offset_of!`, `size_of`, the iceoryx2
//! type names) and the wire's codes: the generated part of `docs/abi.md`,
//! which a test keeps equal to it (`AP_BLESS=1 cargo test -p ipc abi`
//! rewrites it after a deliberate change), and the C header and Python
//! module of [`bindings`].

pub mod bindings;

use core::mem::{align_of, offset_of, size_of};
use std::fmt::Write as _;

use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

use crate::{
    Announce, AnnounceKind, AnnounceReply, AnnounceStatus, InboxKind, ObserveReply, ObserveRequest,
    PatrolKind, PatrolWire, RosterChange, RosterEntry, SensorWire, Wake,
};

/// One field of a payload.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Field {
    /// Its Rust name.
    pub name: &'static str,
    /// Its offset from the payload's start, bytes.
    pub offset: usize,
    /// Its size, bytes.
    pub size: usize,
    /// Its alignment, bytes.
    pub align: usize,
    /// Its Rust type (`u32`, `[u16; 256]`, another payload's name).
    pub ty: &'static str,
    /// What it holds, with its units.
    pub what: &'static str,
}

/// One payload type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Layout {
    /// The Rust type.
    pub rust: &'static str,
    /// The type name iceoryx2 checks when a port is opened.
    pub type_name: &'static str,
    /// `size_of`, bytes.
    pub size: usize,
    /// `align_of`, bytes.
    pub align: usize,
    /// Every field, in order.
    pub fields: Vec<Field>,
}

/// The layout of `$t`, whose fields must all be listed with their types:
/// the closure checks each type, [`Layout::gaps`] that none is left out.
macro_rules! layout {
    ($t:ty { $($f:ident: $ft:ty => $what:literal),+ $(,)? }) => {{
        $(let _: fn(&$t) -> &$ft = |x| &x.$f;)+
        Layout {
            rust: stringify!($t),
            // SAFETY: reads the name the type's `#[type_name]` attribute gives.
            type_name: unsafe { <$t as ZeroCopySend>::type_name() },
            size: size_of::<$t>(),
            align: align_of::<$t>(),
            fields: vec![$(Field {
                name: stringify!($f),
                offset: offset_of!($t, $f),
                size: size_of::<$ft>(),
                align: align_of::<$ft>(),
                ty: stringify!($ft),
                what: $what,
            }),+],
        }
    }};
}

impl Layout {
    /// The bytes no field covers, as (offset, length): padding, which must be
    /// shorter than the next field's alignment (else a field is missing).
    pub fn gaps(&self) -> Vec<(usize, usize)> {
        let mut gaps = Vec::new();
        let mut end = 0;
        for f in &self.fields {
            if f.offset > end {
                gaps.push((end, f.offset - end));
            }
            end = end.max(f.offset + f.size);
        }
        if self.size > end {
            gaps.push((end, self.size - end));
        }
        gaps
    }
}

/// Every payload of a UAV's side of the wire.
pub fn uav_payloads() -> Vec<Layout> {
    use shared::limits::{MAX_RING_LEN, MAX_RING_NAME};
    // The array lengths, spelled as the types are.
    const _: () = assert!(MAX_RING_NAME == 32 && MAX_RING_LEN == 256);
    vec![
        layout!(Announce {
            kind: u32 => "`AnnounceKind` code",
            uav_id: u32 => "the UAV's id, unique in the run",
            pid: u32 => "the announcing process's id (checked against the sender's)",
            source: u32 => "`GRID_SENSOR` (0) for a grid UAV, `k + 1` for declared source `k`",
            fingerprint: u64 => "a declared source's model and sources fingerprint (0 for a grid UAV)",
            cost: f64 => "cost of one reading (budget units)",
            sensor: SensorWire => "its sensor (a grid UAV)",
            patrol: PatrolWire => "its patrol (a grid UAV)",
            inbox: u32 => "`InboxKind` code: the inbox the orchestrator rings",
            reserved: u32 => "zero",
        }),
        layout!(AnnounceReply {
            status: u32 => "`AnnounceStatus` code",
            orchestrator_pid: u32 => "the orchestrator's process id (watch it: the run ends with it)",
            seed: u64 => "the run seed",
            width: u32 => "map width, cells",
            height: u32 => "map height, cells",
            patrol: PatrolWire => "the patrol as resolved (a named ring becomes its cells)",
        }),
        layout!(SensorWire {
            fov: u32 => "side of the square field of view, cells (odd)",
            reserved: u32 => "zero",
            hit: f64 => "P(reporting the true cell | it is in view)",
            in_view_other: f64 => "P(reporting another in-view cell), in total",
        }),
        layout!(PatrolWire {
            kind: u32 => "`PatrolKind` code",
            n_cells: u32 => "entries of `cells` used",
            phase: u32 => "offset into the ring at step 0",
            ring_name_len: u32 => "bytes of `ring_name` used",
            ring_name: [u8; 32] => "UTF-8 name of the scenario's ring (`NamedRing`)",
            cells: [u16; 256] => "cell numbers (row-major, `y * width + x`)",
        }),
        layout!(RosterEntry {
            epoch: u64 => "1, 2, 3, ... (none missing)",
            change: u32 => "`RosterChange` code",
            uav_id: u32 => "the UAV",
            source: u32 => "as `Announce::source`",
            reserved: u32 => "zero",
            episode: u64 => "the episode from which the change applies",
            step: u64 => "the step of that episode from which it applies",
            cost: f64 => "cost of one reading",
            sensor: SensorWire => "its sensor",
            patrol: PatrolWire => "its resolved patrol",
        }),
        layout!(ObserveRequest {
            episode: u64 => "the episode",
            step: u64 => "the step `t` (the UAV is at its step-`t` position)",
            true_cell: u32 => "the robot's true cell after the move",
            reserved: u32 => "zero",
            draw: f64 => "the reading's uniform draw in [0, 1): report the reading its inverse CDF picks",
        }),
        layout!(ObserveReply {
            episode: u64 => "the request entry's episode",
            step: u64 => "the request entry's step",
            uav_id: u32 => "the UAV's id",
            reading: u32 => "the reported cell",
            lost_wakeups: u64 => "lost wake-ups this process has recovered so far (0 if not counted)",
        }),
    ]
}

/// Every code of the wire's enums a UAV reads or writes: (enum, variant,
/// code).
pub fn uav_codes() -> Vec<(&'static str, String, u32)> {
    let mut out = Vec::new();
    let mut add = |what: &'static str, pairs: Vec<(String, u32)>| {
        out.extend(pairs.into_iter().map(|(name, code)| (what, name, code)));
    };
    /// An enum's variants as (name, code).
    macro_rules! codes {
        ($e:ident) => {
            $e::ALL
                .iter()
                .map(|v| (format!("{v:?}"), v.code()))
                .collect()
        };
    }
    add("AnnounceKind", codes!(AnnounceKind));
    add("AnnounceStatus", codes!(AnnounceStatus));
    add("InboxKind", codes!(InboxKind));
    add("RosterChange", codes!(RosterChange));
    add("PatrolKind", codes!(PatrolKind));
    let wakes = [
        Wake::RobotRequest,
        Wake::Announce,
        Wake::Reading,
        Wake::Reply,
        Wake::Observe,
        Wake::Shutdown,
        Wake::Watched,
        Wake::Tick,
    ];
    assert_eq!(wakes.len(), Wake::MAX_ID);
    add(
        "Wake (event id)",
        wakes
            .iter()
            .map(|w| (format!("{w:?}"), w.id().as_value() as u32))
            .collect(),
    );
    out
}

/// A value of [`uav_constants`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Constant {
    /// A string; `{id}` and `{namespace}` stand for a UAV's id and the
    /// run's namespace.
    Text(String),
    /// A number.
    Number(u64),
}

/// The names and numbers a UAV needs beside the payloads, taken from the
/// constants and functions the Rust processes use: (name, value, meaning).
pub fn uav_constants() -> Vec<(&'static str, Constant, &'static str)> {
    use Constant::{Number, Text};
    const ID: u32 = u32::MAX;
    let id = |name: String| Text(name.replace(&ID.to_string(), "{id}"));
    let prefix = crate::Namespace::new("NAMESPACE")
        .map(|ns| ns.prefix().replace("NAMESPACE", "{namespace}"))
        .unwrap_or_default();
    vec![
        (
            "ROOT_PATH",
            Text(format!("{}/", crate::ROOT_DIR)),
            "iceoryx2's root path of every run",
        ),
        ("PREFIX", Text(prefix), "iceoryx2's file prefix of a run"),
        (
            "ROSTER",
            Text(crate::ROSTER.into()),
            "the announcements' request-response service",
        ),
        (
            "ORCHESTRATOR_INBOX",
            Text(crate::ORCHESTRATOR_INBOX.into()),
            "the orchestrator's inbox of iceoryx2's standard event",
        ),
        (
            "UAV_OBSERVE",
            id(crate::uav_observe(ID)),
            "a UAV's observe service (request-response, slices)",
        ),
        (
            "UAV_INBOX",
            id(crate::uav_inbox(ID)),
            "a UAV's inbox of iceoryx2's standard event",
        ),
        (
            "MAX_BATCH",
            Number(shared::limits::MAX_BATCH as u64),
            "most entries of an observe request or reply",
        ),
        (
            "GRID_SENSOR",
            Number(u64::from(crate::GRID_SENSOR)),
            "`Announce::source` of a grid UAV",
        ),
        (
            "MAX_EVENT_ID",
            Number(crate::Wake::MAX_ID as u64),
            "the inboxes' largest event id",
        ),
        (
            "RECHECK_MS",
            Number(crate::wake::RECHECK.as_millis() as u64),
            "the longest a wait should block before the waiter looks for itself",
        ),
    ]
}

/// The generated part of `docs/abi.md`: a table per payload, then the
/// codes.
pub fn markdown() -> String {
    let mut t = String::new();
    for l in uav_payloads() {
        let _ = writeln!(
            t,
            "### `{}` (`{}`): {} bytes, aligned to {}\n",
            l.rust, l.type_name, l.size, l.align
        );
        let _ = writeln!(
            t,
            "| offset | size | field | type | meaning |\n| ---: | ---: | --- | --- | --- |"
        );
        let mut rows: Vec<(usize, String)> = l
            .fields
            .iter()
            .map(|f| {
                (
                    f.offset,
                    format!(
                        "| {} | {} | `{}` | `{}` | {} |",
                        f.offset, f.size, f.name, f.ty, f.what
                    ),
                )
            })
            .collect();
        rows.extend(
            l.gaps()
                .into_iter()
                .map(|(at, n)| (at, format!("| {at} | {n} | (padding) | | zero |"))),
        );
        rows.sort();
        for (_, row) in rows {
            let _ = writeln!(t, "{row}");
        }
        t.push('\n');
    }
    let _ = writeln!(
        t,
        "### Names and numbers\n\n| name | value | meaning |\n| --- | --- | --- |"
    );
    for (name, value, what) in uav_constants() {
        let value = match value {
            Constant::Text(s) => format!("`{s}`"),
            Constant::Number(n) => n.to_string(),
        };
        let _ = writeln!(t, "| `{name}` | {value} | {what} |");
    }
    let _ = writeln!(
        t,
        "\n### Codes\n\n| enum | variant | code |\n| --- | --- | ---: |"
    );
    for (what, name, code) in uav_codes() {
        let _ = writeln!(t, "| `{what}` | `{name}` | {code} |");
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    const BEGIN: &str = "<!-- generated by ipc::abi: begin -->\n";
    const END: &str = "<!-- generated by ipc::abi: end -->";

    #[test]
    fn every_field_is_listed_and_padding_is_only_padding() {
        for l in uav_payloads() {
            let mut at = 0;
            for f in &l.fields {
                assert!(f.offset >= at, "{}: {} overlaps", l.rust, f.name);
                at = f.offset + f.size;
            }
            for (offset, len) in l.gaps() {
                let next = l.fields.iter().find(|f| f.offset == offset + len);
                let align = next.map_or(l.align, |f| f.align);
                assert!(
                    len < align,
                    "{}: {len} bytes at {offset} are no field's: is one missing from ipc::abi?",
                    l.rust
                );
            }
            assert!(
                l.type_name.starts_with("ap."),
                "{}: {}",
                l.rust,
                l.type_name
            );
        }
    }

    #[test]
    fn a_missing_field_shows_as_a_gap() {
        let mut l = uav_payloads().remove(5);
        assert_eq!(l.rust, "ObserveRequest");
        assert!(l.gaps().is_empty());
        l.fields.remove(2);
        assert_eq!(l.gaps(), vec![(16, 4)]);
    }

    // docs/abi.md carries the tables `markdown` makes, between its markers.
    #[test]
    fn docs_abi_md_is_the_types_layout() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/abi.md");
        let text = std::fs::read_to_string(&path).expect("reading docs/abi.md");
        let (head, rest) = text
            .split_once(BEGIN)
            .expect("docs/abi.md: no begin marker");
        let (_, tail) = rest.split_once(END).expect("docs/abi.md: no end marker");
        let want = format!("{head}{BEGIN}{}{END}{tail}", markdown());
        if std::env::var_os("AP_BLESS").is_some() {
            std::fs::write(&path, &want).expect("writing docs/abi.md");
            return;
        }
        assert!(
            text == want,
            "docs/abi.md's layout tables are not the types' (a field changed?): check the change, then `AP_BLESS=1 cargo test -p ipc abi` rewrites them"
        );
    }
}
