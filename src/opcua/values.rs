//! What the server publishes, independent of where it sits in the address space: the
//! status code of a tag's quality, the wall time of a scan timestamp, and the controller's
//! and the scan's variables as one table each (name, description, unit, how to read it from
//! a snapshot), read by both the address space builder and the updater.
//!
//! Nothing here panics.

use std::time::{SystemTime, UNIX_EPOCH};

use opcua::types::{DataTypeId, DateTime, StatusCode, Variant};
use runtime::control::InterlockId;
use runtime::events::LinkState;
use runtime::image::{Quality, Tag};
use runtime::snapshot::SnapshotView;

/// The status code of a tag: its quality, or BadWaitingForInitialData for a tag never
/// exchanged (its time is 0, [`runtime::image`]'s initial tag).
pub fn tag_status(tag: &Tag) -> StatusCode {
    if tag.time_ns == 0 {
        return StatusCode::BadWaitingForInitialData;
    }
    match tag.quality {
        Quality::Good => StatusCode::Good,
        // OPC UA Part 4, 7.34.2: "whatever was updating this value has stopped doing so":
        // the value is the last good one.
        Quality::Stale => StatusCode::UncertainLastUsableValue,
        Quality::Bad => StatusCode::Bad,
        Quality::CommLost => StatusCode::BadCommunicationError,
    }
}

/// OPC UA DateTime ticks (100 ns) from 1601-01-01 to the Unix epoch (Part 6, 5.2.2.5).
const TICKS_TO_UNIX_EPOCH: i64 = 116_444_736_000_000_000;

/// Converts the scan's monotonic timestamps ([`runtime::timing::now_ns`]) to wall time by
/// one pair of readings of both clocks taken at start: a later step of the wall clock
/// (NTP, a manual set) does not move the timestamps of the scans.
#[derive(Debug, Clone, Copy)]
pub struct WallClock {
    unix_ns: i128,
    monotonic_ns: u64,
}

impl WallClock {
    /// Both clocks now.
    pub fn anchor() -> WallClock {
        let monotonic_ns = runtime::timing::now_ns();
        // A system clock before 1970 is taken as 1970: the timestamps stay ordered.
        let unix_ns = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as i128);
        WallClock {
            unix_ns,
            monotonic_ns,
        }
    }

    /// The wall time of the monotonic reading `monotonic_ns`.
    pub fn date_time(&self, monotonic_ns: u64) -> DateTime {
        let unix_ns = self.unix_ns + i128::from(monotonic_ns) - i128::from(self.monotonic_ns);
        let ticks = i64::try_from(unix_ns / 100).unwrap_or(0) + TICKS_TO_UNIX_EPOCH;
        DateTime::from(ticks.max(0))
    }
}

/// A value of a variable: the three OPC UA built-in types the server uses.
#[derive(Debug, Clone, Copy)]
pub enum Scalar {
    /// Double.
    Double(f64),
    /// UInt64.
    UInt64(u64),
    /// Boolean.
    Boolean(bool),
}

impl Scalar {
    /// Whether both are the same value (NaN equals NaN: bit for bit).
    pub fn same(self, other: Scalar) -> bool {
        match (self, other) {
            (Scalar::Double(a), Scalar::Double(b)) => a.to_bits() == b.to_bits(),
            (Scalar::UInt64(a), Scalar::UInt64(b)) => a == b,
            (Scalar::Boolean(a), Scalar::Boolean(b)) => a == b,
            _ => false,
        }
    }
}

impl From<Scalar> for Variant {
    fn from(s: Scalar) -> Variant {
        match s {
            Scalar::Double(v) => Variant::Double(v),
            Scalar::UInt64(v) => Variant::UInt64(v),
            Scalar::Boolean(v) => Variant::Boolean(v),
        }
    }
}

/// The OPC UA type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Double.
    Double,
    /// UInt64.
    UInt64,
    /// Boolean.
    Boolean,
}

impl Kind {
    /// The data type's node.
    pub fn data_type(self) -> DataTypeId {
        match self {
            Kind::Double => DataTypeId::Double,
            Kind::UInt64 => DataTypeId::UInt64,
            Kind::Boolean => DataTypeId::Boolean,
        }
    }

    /// The value a variable of this kind holds while it has none (its status says why).
    pub fn placeholder(self) -> Scalar {
        match self {
            Kind::Double => Scalar::Double(f64::NAN),
            Kind::UInt64 => Scalar::UInt64(0),
            Kind::Boolean => Scalar::Boolean(false),
        }
    }
}

/// One variable computed from a snapshot (not a tag): the controller's, a device's, an
/// interlock's or the scan's.
#[derive(Debug)]
pub struct Field {
    /// Browse name (the snapshot's field name).
    pub name: &'static str,
    /// Description.
    pub description: &'static str,
    /// Engineering unit ("" = none).
    pub unit: &'static str,
    /// Its type.
    pub kind: Kind,
    /// The status while [`Field::read`] has no value.
    pub absent: StatusCode,
    /// Its value in a snapshot, `index` the device's or interlock's (unused otherwise);
    /// None when there is none (status [`Field::absent`]).
    pub read: fn(&SnapshotView, usize) -> Option<Scalar>,
}

/// A finite number, or None.
fn finite(v: f64) -> Option<Scalar> {
    v.is_finite().then_some(Scalar::Double(v))
}

/// The controller's variables.
pub const CONTROLLER: [Field; 9] = [
    Field {
        name: "vacuum_pump_1_priming_s",
        description: "Current action: vacuum pump 1's priming (on) time of its next cycle; 0 = no cycle",
        unit: "s",
        kind: Kind::Double,
        absent: StatusCode::Bad,
        read: |v, _| finite(v.controller.action.vacuum_pump_1_priming_s),
    },
    Field {
        name: "vacuum_pump_2_priming_s",
        description: "Current action: vacuum pump 2's priming (on) time of its next cycle; 0 = no cycle",
        unit: "s",
        kind: Kind::Double,
        absent: StatusCode::Bad,
        read: |v, _| finite(v.controller.action.vacuum_pump_2_priming_s),
    },
    Field {
        name: "belt_conveyor_rpm",
        description: "Current action: belt conveyor speed; 0 = off",
        unit: "rpm",
        kind: Kind::Double,
        absent: StatusCode::Bad,
        read: |v, _| finite(v.controller.action.belt_conveyor_rpm),
    },
    Field {
        name: "vibration_conveyor_on",
        description: "Current action: vibration conveyor on",
        unit: "",
        kind: Kind::Boolean,
        absent: StatusCode::Bad,
        read: |v, _| Some(Scalar::Boolean(v.controller.action.vibration_conveyor_on)),
    },
    Field {
        name: "episode",
        description: "Episodes completed",
        unit: "",
        kind: Kind::UInt64,
        absent: StatusCode::Bad,
        read: |v, _| Some(Scalar::UInt64(v.controller.episode)),
    },
    Field {
        name: "plant_time_s",
        description: "Plant time of the run",
        unit: "s",
        kind: Kind::Double,
        absent: StatusCode::Bad,
        read: |v, _| finite(v.controller.plant_time_s),
    },
    Field {
        name: "energy_kj",
        description: "Energy of the run so far (supply stations)",
        unit: "kJ",
        kind: Kind::Double,
        absent: StatusCode::Bad,
        read: |v, _| finite(v.controller.energy_kj),
    },
    Field {
        name: "episode_energy_per_litre_j",
        description: "Energy per litre delivered in the current episode so far",
        unit: "J/L",
        kind: Kind::Double,
        // Before the episode's first litre there is no ratio yet.
        absent: StatusCode::BadWaitingForInitialData,
        read: |v, _| finite(v.controller.episode_energy_per_litre_j),
    },
    Field {
        name: "exploration_sigma",
        description: "The learner's exploration width: its action noise's standard deviation as a fraction of each action's range",
        unit: "",
        kind: Kind::Double,
        // A controller that does not explore has none.
        absent: StatusCode::BadNotSupported,
        read: |v, _| finite(v.controller.exploration_sigma),
    },
];

/// The scan statistics' variables.
pub const SCAN: [Field; 8] = [
    Field {
        name: "scans",
        description: "Scans run",
        unit: "",
        kind: Kind::UInt64,
        absent: StatusCode::Bad,
        read: |v, _| Some(Scalar::UInt64(v.scan.scans)),
    },
    Field {
        name: "overruns",
        description: "Scans that took longer than the cycle",
        unit: "",
        kind: Kind::UInt64,
        absent: StatusCode::Bad,
        read: |v, _| Some(Scalar::UInt64(v.scan.overruns)),
    },
    Field {
        name: "missed_cycles",
        description: "Cycles skipped after an overrun",
        unit: "",
        kind: Kind::UInt64,
        absent: StatusCode::Bad,
        read: |v, _| Some(Scalar::UInt64(v.scan.missed_cycles)),
    },
    Field {
        name: "comm_lost_cycles",
        description: "Scans without communication to a device",
        unit: "",
        kind: Kind::UInt64,
        absent: StatusCode::Bad,
        read: |v, _| Some(Scalar::UInt64(v.scan.comm_lost_cycles)),
    },
    Field {
        name: "exec_last_us",
        description: "The last scan's execution time (read to write)",
        unit: "us",
        kind: Kind::Double,
        absent: StatusCode::BadWaitingForInitialData,
        read: |v, _| finite(v.scan.exec_last_us),
    },
    Field {
        name: "lateness_p50_us",
        description: "Wake-up lateness of the scans, median",
        unit: "us",
        kind: Kind::Double,
        absent: StatusCode::BadWaitingForInitialData,
        read: |v, _| finite(v.scan.lateness_p50_us),
    },
    Field {
        name: "lateness_p99_us",
        description: "Wake-up lateness of the scans, 99th percentile",
        unit: "us",
        kind: Kind::Double,
        absent: StatusCode::BadWaitingForInitialData,
        read: |v, _| finite(v.scan.lateness_p99_us),
    },
    Field {
        name: "lateness_max_us",
        description: "Wake-up lateness of the scans, largest",
        unit: "us",
        kind: Kind::Double,
        absent: StatusCode::BadWaitingForInitialData,
        read: |v, _| finite(v.scan.lateness_max_us),
    },
];

/// Each device's variables (`index` = the device's in the map).
pub const DEVICE: [Field; 3] = [
    Field {
        name: "link_up",
        description: "The last scan had communication with the device",
        unit: "",
        kind: Kind::Boolean,
        // No scan yet.
        absent: StatusCode::BadWaitingForInitialData,
        read: |v, i| match v.devices.get(i)?.link {
            LinkState::Unknown => None,
            LinkState::Up => Some(Scalar::Boolean(true)),
            LinkState::Lost => Some(Scalar::Boolean(false)),
        },
    },
    Field {
        name: "reconnects",
        description: "Connections re-established after a loss",
        unit: "",
        kind: Kind::UInt64,
        absent: StatusCode::Bad,
        read: |v, i| Some(Scalar::UInt64(v.devices.get(i)?.reconnects)),
    },
    Field {
        name: "failed_requests",
        description: "Modbus requests that failed",
        unit: "",
        kind: Kind::UInt64,
        absent: StatusCode::Bad,
        read: |v, i| Some(Scalar::UInt64(v.devices.get(i)?.failed_requests)),
    },
];

/// Each interlock's variables (`index` = the interlock's in [`InterlockId::ALL`]).
pub const INTERLOCK: [Field; 2] = [
    Field {
        name: "active",
        description: "The interlock holds an actuator off in the current scan",
        unit: "",
        kind: Kind::Boolean,
        absent: StatusCode::Bad,
        read: |v, i| Some(Scalar::Boolean(v.interlocks.get(i)?.active)),
    },
    Field {
        name: "trips",
        description: "Times the interlock became active",
        unit: "",
        kind: Kind::UInt64,
        absent: StatusCode::Bad,
        read: |v, i| Some(Scalar::UInt64(v.interlocks.get(i)?.trips)),
    },
];

/// The interlocks' names, in snapshot order.
pub fn interlock_names() -> impl Iterator<Item = &'static str> {
    InterlockId::ALL.into_iter().map(InterlockId::name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tag(quality: Quality, time_ns: u64) -> Tag {
        Tag {
            value: 1.0,
            raw: 1,
            quality,
            time_ns,
        }
    }

    #[test]
    fn each_quality_has_its_status_code() {
        let table = [
            (Quality::Good, 5, StatusCode::Good),
            (Quality::Stale, 5, StatusCode::UncertainLastUsableValue),
            (Quality::Bad, 5, StatusCode::Bad),
            (Quality::CommLost, 5, StatusCode::BadCommunicationError),
            (Quality::CommLost, 0, StatusCode::BadWaitingForInitialData),
        ];
        for (quality, time, status) in table {
            assert_eq!(
                tag_status(&tag(quality, time)),
                status,
                "{quality:?} at {time}"
            );
        }
    }

    #[test]
    fn monotonic_times_become_wall_times_at_the_anchor_offset() {
        // 2026-01-01T00:00:00Z = 1_767_225_600 s after the Unix epoch.
        let clock = WallClock {
            unix_ns: 1_767_225_600 * 1_000_000_000,
            monotonic_ns: 5_000_000_000,
        };
        let table: [(u64, i64); 3] = [
            (5_000_000_000, 0),
            (5_000_000_100, 1),
            (6_500_000_000, 15_000_000),
        ];
        let at_anchor = 1_767_225_600 * 10_000_000 + TICKS_TO_UNIX_EPOCH;
        for (monotonic, ticks_after) in table {
            assert_eq!(
                clock.date_time(monotonic).ticks(),
                at_anchor + ticks_after,
                "{monotonic}"
            );
        }
        // Earlier than the anchor: before it, not wrapped.
        assert_eq!(
            clock.date_time(4_000_000_000).ticks(),
            at_anchor - 10_000_000
        );
    }

    #[test]
    fn field_names_are_unique_in_each_folder() {
        for fields in [&CONTROLLER[..], &SCAN, &DEVICE, &INTERLOCK] {
            let mut names: Vec<&str> = fields.iter().map(|f| f.name).collect();
            names.sort_unstable();
            names.dedup();
            assert_eq!(names.len(), fields.len());
        }
    }
}
