//! The live state of a running scan for readers on other threads (an OPC UA server, a
//! display): published by the scan at the end of every scan, read without ever making the
//! scan wait. A seqlock made of atomics only (the crate has no `unsafe`): one sequence
//! counter and one atomic cell per value.
//!
//! What is published ([`SnapshotView`]): every tag of the image (value, raw, quality, time
//! of the read, in map order), each device's link and counters, each interlock's state and
//! trips, the controller's action in force, exploration width and episode, and the scan's
//! statistics.
//!
//! Guarantees:
//!
//! - The writer ([`Snapshot::publish`], called by [`crate::scan::Scanner`] when a snapshot is
//!   attached) never waits and never allocates: two `fetch_add`s, a fence and one relaxed
//!   store per cell. Every cell is allocated once, in [`Snapshot::new`].
//! - A reader ([`Snapshot::read_into`]) never blocks the writer and never allocates into a
//!   view made for the snapshot ([`SnapshotView::new`]). It tries a bounded number of times
//!   ([`READ_TRIES`]); when every try met a publish in progress (or nothing was published
//!   yet) it returns false, and the view's contents are then no reading (possibly cells of
//!   two scans): read again before use.
//! - A successful read is one publish, whole: every cell from the same scan. A reader may
//!   miss publishes (it sees the latest one at the time it reads), never a torn one.
//! - One writer at a time: the scanner owns the publishing. Two threads publishing into the
//!   same snapshot at once would let readers see cells of both (never undefined behaviour).
//! - Nothing here panics. A view made for another snapshot is resized on its first read (the
//!   one case that allocates); [`crate::scan::Scanner::attach_snapshot`] refuses a snapshot
//!   made for another map.
//!
//! Memory ordering (the seqlock; the sequence `seq` is even when no publish is in progress):
//!
//! - Writer: `seq.fetch_add(1, Relaxed)` makes it odd; `fence(Release)`; relaxed stores of
//!   every cell; `seq.fetch_add(1, Release)` makes it even again.
//! - Reader: `s1 = seq.load(Acquire)`, odd → try again; relaxed loads of every cell;
//!   `fence(Acquire)`; `seq.load(Relaxed) == s1`, else try again.
//!
//! Why a read that passes both checks saw one publish only: the `Acquire` load of `s1`
//! synchronises with the `Release` increment that made `s1` even, so every store of that
//! publish (and of the ones before) happens before the reader's loads: no cell reads older
//! than publish `s1`. If a loaded cell came from a later publish, that publish's store
//! follows its `fence(Release)`, which follows its odd increment; the reader's
//! `fence(Acquire)` after reading that store synchronises with the writer's fence, so the
//! odd increment happens before the reader's second load of `seq`, which then reads at
//! least `s1 + 1 ≠ s1`: the read is rejected. (The pattern of Boehm, "Can seqlocks get along
//! with programming language memory models?", 2012, with the data as relaxed atomics.)

use core::sync::atomic::{AtomicBool, AtomicU8, AtomicU32, AtomicU64, Ordering, fence};

use crate::control::{Action, InterlockId};
use crate::events::LinkState;
use crate::image::{Quality, Tag};
use crate::io_map::IoMap;

/// How many times [`Snapshot::read_into`] tries before it gives up for now.
pub const READ_TRIES: u32 = 4;

/// The scan statistics' percentiles are recomputed from the histogram once per this many
/// scans (the first scan included), never by copying the histogram per scan.
pub const LATENESS_EVERY_SCANS: u64 = 100;

/// One device's live state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeviceLive {
    /// Its link in the last scan ([`LinkState::Unknown`] before the first publish).
    pub link: LinkState,
    /// Its transport's reconnects so far.
    pub reconnects: u64,
    /// Its failed requests so far (reads and writes).
    pub failed_requests: u64,
}

/// One interlock's live state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InterlockLive {
    /// It forced an actuator off in the last scan.
    pub active: bool,
    /// Its trips so far.
    pub trips: u64,
}

/// The controller's live state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerLive {
    /// The action in force: the last one decided, after sanitizing, before the interlocks.
    pub action: Action,
    /// The controller's exploration width ([`crate::control::Controller::exploration_sigma`]:
    /// a learner's σ as a fraction of each continuous action's range); NaN for a controller
    /// that does not explore.
    pub exploration_sigma: f64,
    /// Episodes ended so far.
    pub episode: u64,
    /// Plant time of the last scan (s).
    pub plant_time_s: f64,
    /// Supply-station energy so far this run (kJ), from the device's meters.
    pub energy_kj: f64,
    /// The running episode's energy per litre delivered so far (J/L), measured
    /// ([`crate::episode::EpisodeAccount::running_energy_per_litre_j`]); NaN before any litre
    /// or when it cannot be right.
    pub episode_energy_per_litre_j: f64,
}

/// The scan's live statistics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanLive {
    /// Scans done.
    pub scans: u64,
    /// Wake-ups past the deadline.
    pub overruns: u64,
    /// Deadlines skipped.
    pub missed_cycles: u64,
    /// Scans with any device lost.
    pub comm_lost_cycles: u64,
    /// The last scan's execution time (µs): read, logic and write.
    pub exec_last_us: f64,
    /// Wake-up lateness, median (µs; recomputed every [`LATENESS_EVERY_SCANS`] scans; 0 in
    /// the virtual clock, which does not wait).
    pub lateness_p50_us: f64,
    /// Wake-up lateness, 99th percentile (µs; as the median).
    pub lateness_p99_us: f64,
    /// Wake-up lateness, maximum (µs; as the median).
    pub lateness_max_us: f64,
}

/// What one scan publishes (the writer's side of a [`SnapshotView`]).
#[derive(Debug, Clone, Copy)]
pub struct Publish<'a> {
    /// The image's tags, map order.
    pub tags: &'a [Tag],
    /// The devices, map order.
    pub devices: &'a [DeviceLive],
    /// The interlocks, [`InterlockId::ALL`] order.
    pub interlocks: &'a [InterlockLive; InterlockId::COUNT],
    /// The controller.
    pub controller: ControllerLive,
    /// The scan's statistics.
    pub scan: ScanLive,
}

/// One consistent reading of a [`Snapshot`] (plain data).
#[derive(Debug, Clone, PartialEq)]
pub struct SnapshotView {
    /// The publish's sequence number ([`Snapshot::sequence`]).
    pub sequence: u64,
    /// The image's tags, index = the signal's index in map order
    /// ([`crate::io_map::SignalId`]), as the image held them at the end of the scan.
    pub tags: Vec<Tag>,
    /// The devices, map order.
    pub devices: Vec<DeviceLive>,
    /// The interlocks, [`InterlockId::ALL`] order.
    pub interlocks: Vec<InterlockLive>,
    /// The controller.
    pub controller: ControllerLive,
    /// The scan's statistics.
    pub scan: ScanLive,
}

impl SnapshotView {
    /// A view with room for every cell of `snapshot` (nothing read yet).
    pub fn new(snapshot: &Snapshot) -> SnapshotView {
        SnapshotView {
            sequence: 0,
            tags: vec![EMPTY_TAG; snapshot.tags.len()],
            devices: vec![EMPTY_DEVICE; snapshot.devices.len()],
            interlocks: vec![EMPTY_INTERLOCK; InterlockId::COUNT],
            controller: ControllerLive {
                action: Action::OFF,
                exploration_sigma: f64::NAN,
                episode: 0,
                plant_time_s: 0.0,
                energy_kj: 0.0,
                episode_energy_per_litre_j: f64::NAN,
            },
            scan: ScanLive {
                scans: 0,
                overruns: 0,
                missed_cycles: 0,
                comm_lost_cycles: 0,
                exec_last_us: 0.0,
                lateness_p50_us: 0.0,
                lateness_p99_us: 0.0,
                lateness_max_us: 0.0,
            },
        }
    }
}

const EMPTY_TAG: Tag = Tag {
    value: 0.0,
    raw: 0,
    quality: Quality::CommLost,
    time_ns: 0,
};

const EMPTY_DEVICE: DeviceLive = DeviceLive {
    link: LinkState::Unknown,
    reconnects: 0,
    failed_requests: 0,
};

const EMPTY_INTERLOCK: InterlockLive = InterlockLive {
    active: false,
    trips: 0,
};

/// A quality as stored in its cell.
const fn quality_code(q: Quality) -> u8 {
    match q {
        Quality::Good => 0,
        Quality::Stale => 1,
        Quality::Bad => 2,
        Quality::CommLost => 3,
    }
}

/// The quality of a cell; only [`quality_code`]'s codes are ever stored (3 and above read
/// as CommLost).
const fn quality_of(code: u8) -> Quality {
    match code {
        0 => Quality::Good,
        1 => Quality::Stale,
        2 => Quality::Bad,
        _ => Quality::CommLost,
    }
}

/// An `f64` cell (its bits).
#[derive(Debug, Default)]
struct F64Cell(AtomicU64);

impl F64Cell {
    fn store(&self, v: f64) {
        self.0.store(v.to_bits(), Ordering::Relaxed);
    }
    fn load(&self) -> f64 {
        f64::from_bits(self.0.load(Ordering::Relaxed))
    }
}

/// A `u64` cell.
#[derive(Debug, Default)]
struct U64Cell(AtomicU64);

impl U64Cell {
    fn store(&self, v: u64) {
        self.0.store(v, Ordering::Relaxed);
    }
    fn load(&self) -> u64 {
        self.0.load(Ordering::Relaxed)
    }
}

#[derive(Debug, Default)]
struct TagCell {
    value: F64Cell,
    raw: AtomicU32,
    quality: AtomicU8,
    time_ns: U64Cell,
}

#[derive(Debug, Default)]
struct DeviceCell {
    link: AtomicU8,
    reconnects: U64Cell,
    failed_requests: U64Cell,
}

#[derive(Debug, Default)]
struct InterlockCell {
    active: AtomicBool,
    trips: U64Cell,
}

#[derive(Debug, Default)]
struct ControllerCells {
    pump_1_priming_s: F64Cell,
    pump_2_priming_s: F64Cell,
    belt_conveyor_rpm: F64Cell,
    vibration_conveyor_on: AtomicBool,
    exploration_sigma: F64Cell,
    episode: U64Cell,
    plant_time_s: F64Cell,
    energy_kj: F64Cell,
    episode_energy_per_litre_j: F64Cell,
}

#[derive(Debug, Default)]
struct ScanCells {
    scans: U64Cell,
    overruns: U64Cell,
    missed_cycles: U64Cell,
    comm_lost_cycles: U64Cell,
    exec_last_us: F64Cell,
    lateness_p50_us: F64Cell,
    lateness_p99_us: F64Cell,
    lateness_max_us: F64Cell,
}

/// The live state of a running scan, published by the scan at the end of every scan and
/// read by other threads without ever making the scan wait (an all-atomic seqlock: single
/// writer). See the module documentation.
#[derive(Debug)]
pub struct Snapshot {
    seq: AtomicU64,
    tags: Box<[TagCell]>,
    devices: Box<[DeviceCell]>,
    interlocks: [InterlockCell; InterlockId::COUNT],
    controller: ControllerCells,
    scan: ScanCells,
}

impl Snapshot {
    /// Cells for every signal of `map` (map order, the index of its
    /// [`crate::io_map::SignalId`]), every device of the map and every interlock
    /// ([`InterlockId::ALL`] order).
    pub fn new(map: &IoMap) -> Snapshot {
        Snapshot {
            seq: AtomicU64::new(0),
            tags: map.signals().iter().map(|_| TagCell::default()).collect(),
            devices: map
                .devices()
                .iter()
                .map(|_| DeviceCell::default())
                .collect(),
            interlocks: core::array::from_fn(|_| InterlockCell::default()),
            controller: ControllerCells::default(),
            scan: ScanCells::default(),
        }
    }

    /// Number of signal cells (the map's signals).
    pub fn signals(&self) -> usize {
        self.tags.len()
    }

    /// Number of device cells (the map's devices).
    pub fn devices(&self) -> usize {
        self.devices.len()
    }

    /// Even and growing by 2 per publish; 0 = nothing published yet (odd: a publish is in
    /// progress).
    pub fn sequence(&self) -> u64 {
        self.seq.load(Ordering::Acquire)
    }

    /// Publish one scan's state (the single writer: the scanner). Never waits, never
    /// allocates. Cells beyond the lengths of `p`'s slices keep their last values (the
    /// scanner's are the snapshot's by [`crate::scan::Scanner::attach_snapshot`]).
    pub fn publish(&self, p: &Publish<'_>) {
        self.seq.fetch_add(1, Ordering::Relaxed);
        fence(Ordering::Release);
        for (cell, tag) in self.tags.iter().zip(p.tags) {
            cell.value.store(tag.value);
            cell.raw.store(tag.raw, Ordering::Relaxed);
            cell.quality
                .store(quality_code(tag.quality), Ordering::Relaxed);
            cell.time_ns.store(tag.time_ns);
        }
        for (cell, d) in self.devices.iter().zip(p.devices) {
            cell.link.store(d.link.code(), Ordering::Relaxed);
            cell.reconnects.store(d.reconnects);
            cell.failed_requests.store(d.failed_requests);
        }
        for (cell, i) in self.interlocks.iter().zip(p.interlocks) {
            cell.active.store(i.active, Ordering::Relaxed);
            cell.trips.store(i.trips);
        }
        let (c, live) = (&self.controller, &p.controller);
        c.pump_1_priming_s
            .store(live.action.vacuum_pump_1_priming_s);
        c.pump_2_priming_s
            .store(live.action.vacuum_pump_2_priming_s);
        c.belt_conveyor_rpm.store(live.action.belt_conveyor_rpm);
        c.vibration_conveyor_on
            .store(live.action.vibration_conveyor_on, Ordering::Relaxed);
        c.exploration_sigma.store(live.exploration_sigma);
        c.episode.store(live.episode);
        c.plant_time_s.store(live.plant_time_s);
        c.energy_kj.store(live.energy_kj);
        c.episode_energy_per_litre_j
            .store(live.episode_energy_per_litre_j);
        let (s, live) = (&self.scan, &p.scan);
        s.scans.store(live.scans);
        s.overruns.store(live.overruns);
        s.missed_cycles.store(live.missed_cycles);
        s.comm_lost_cycles.store(live.comm_lost_cycles);
        s.exec_last_us.store(live.exec_last_us);
        s.lateness_p50_us.store(live.lateness_p50_us);
        s.lateness_p99_us.store(live.lateness_p99_us);
        s.lateness_max_us.store(live.lateness_max_us);
        self.seq.fetch_add(1, Ordering::Release);
    }

    /// Copy the latest consistent publish into `view` (made by [`SnapshotView::new`]).
    /// False when each of [`READ_TRIES`] tries met a publish in progress, or when nothing
    /// was published yet: read again later (the view's contents are then not a reading).
    /// Never blocks; allocates only to resize a view made for another snapshot.
    pub fn read_into(&self, view: &mut SnapshotView) -> bool {
        view.tags.resize(self.tags.len(), EMPTY_TAG);
        view.devices.resize(self.devices.len(), EMPTY_DEVICE);
        view.interlocks.resize(InterlockId::COUNT, EMPTY_INTERLOCK);
        for _ in 0..READ_TRIES {
            let s1 = self.seq.load(Ordering::Acquire);
            if s1 == 0 {
                return false;
            }
            if s1 % 2 == 1 {
                core::hint::spin_loop();
                continue;
            }
            self.load_cells(view);
            fence(Ordering::Acquire);
            if self.seq.load(Ordering::Relaxed) == s1 {
                view.sequence = s1;
                return true;
            }
        }
        false
    }

    /// Relaxed loads of every cell into `view` (sized for this snapshot).
    fn load_cells(&self, view: &mut SnapshotView) {
        for (tag, cell) in view.tags.iter_mut().zip(self.tags.iter()) {
            *tag = Tag {
                value: cell.value.load(),
                raw: cell.raw.load(Ordering::Relaxed),
                quality: quality_of(cell.quality.load(Ordering::Relaxed)),
                time_ns: cell.time_ns.load(),
            };
        }
        for (d, cell) in view.devices.iter_mut().zip(self.devices.iter()) {
            *d = DeviceLive {
                link: LinkState::from_code(cell.link.load(Ordering::Relaxed)),
                reconnects: cell.reconnects.load(),
                failed_requests: cell.failed_requests.load(),
            };
        }
        for (i, cell) in view.interlocks.iter_mut().zip(&self.interlocks) {
            *i = InterlockLive {
                active: cell.active.load(Ordering::Relaxed),
                trips: cell.trips.load(),
            };
        }
        let c = &self.controller;
        view.controller = ControllerLive {
            action: Action {
                vacuum_pump_1_priming_s: c.pump_1_priming_s.load(),
                vacuum_pump_2_priming_s: c.pump_2_priming_s.load(),
                belt_conveyor_rpm: c.belt_conveyor_rpm.load(),
                vibration_conveyor_on: c.vibration_conveyor_on.load(Ordering::Relaxed),
            },
            exploration_sigma: c.exploration_sigma.load(),
            episode: c.episode.load(),
            plant_time_s: c.plant_time_s.load(),
            energy_kj: c.energy_kj.load(),
            episode_energy_per_litre_j: c.episode_energy_per_litre_j.load(),
        };
        let s = &self.scan;
        view.scan = ScanLive {
            scans: s.scans.load(),
            overruns: s.overruns.load(),
            missed_cycles: s.missed_cycles.load(),
            comm_lost_cycles: s.comm_lost_cycles.load(),
            exec_last_us: s.exec_last_us.load(),
            lateness_p50_us: s.lateness_p50_us.load(),
            lateness_p99_us: s.lateness_p99_us.load(),
            lateness_max_us: s.lateness_max_us.load(),
        };
    }
}

#[cfg(test)]
mod tests;
