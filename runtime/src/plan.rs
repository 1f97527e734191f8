//! The request plan: which Modbus requests one scan makes, computed once at load.
//!
//! Each device of the map has its own requests (a request never spans two devices; the
//! requests are in device order, then table order): with several devices, each device's
//! requests go to its own transport ([`Request::device`]).
//!
//! Coalescing: the signals of each device's table are sorted by address and
//! grouped greedily into runs; a run becomes one request. A read run may bridge up to
//! `[device] max_gap` unmapped addresses; a write run never bridges a gap (it would overwrite
//! registers the map does not own). A run is split so that no request exceeds the spec's
//! quantity limits (Modbus Application Protocol Specification V1.1b3 section 6: read 2000
//! bits / 125 registers, write 1968 coils / 123 registers), and never inside a 32-bit signal,
//! so a value is always read or written by one request (no torn values). Bits of one
//! register (`bit = N`) share its span: the register is read once, by one request, however
//! many of its bits are mapped.
//!
//! Inputs are the signals with `access = read` (any table, FC 1–4); outputs are the signals
//! with `access = write` (coils FC 15, holding registers FC 16). Outputs the caller names as
//! *on demand* stay out of the cyclic write set and get one request each (e.g. the simulator's
//! lockstep `step` register, written only in lockstep mode, while setpoint and heartbeat go out
//! in one FC 16 every scan).
//!
//! Each request owns a slice of one of two buffers (bits, words) of the I/O image; a signal's
//! slot is its offset in that buffer. The plan allocates at construction only and never panics.

use std::ops::Range;

use crate::io_map::{Access, DeviceId, IoMap, SignalId};
use crate::modbus::{FunctionCode, Table};

/// One planned request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Request {
    /// The device the request goes to.
    pub device: DeviceId,
    /// Function code.
    pub function: FunctionCode,
    /// Table.
    pub table: Table,
    /// First 0-based address.
    pub address: u16,
    /// Number of bits or registers.
    pub quantity: u16,
    /// Start of the request's slice of the image buffer (bits or words by table).
    pub(crate) buf_start: u32,
    /// The signals served, as a range of [`Plan::members`].
    pub(crate) members: (u32, u32),
}

impl Request {
    /// The request's signals as a range of indices into the plan's member list.
    pub(crate) fn member_range(&self) -> Range<usize> {
        self.members.0 as usize..self.members.1 as usize
    }

    /// The request's slice of its image buffer.
    pub(crate) fn buf(&self) -> Range<usize> {
        let start = self.buf_start as usize;
        start..start + usize::from(self.quantity)
    }
}

/// Why a plan cannot be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    /// An on-demand id that is not in the map.
    #[error("on-demand signal #{0} is not in the map")]
    UnknownSignal(usize),
    /// An on-demand signal that the soft-PLC does not write.
    #[error("on-demand signal \"{0}\" is not an output (access = \"write\")")]
    NotAnOutput(String),
}

/// The request plan of one map. See the module documentation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Plan {
    reads: Vec<Request>,
    writes: Vec<Request>,
    on_demand: Vec<Request>,
    members: Vec<SignalId>,
    /// Per signal: offset of its first entry in the bits or words buffer.
    slots: Vec<u32>,
    /// Per signal: index into `on_demand`, if on demand.
    on_demand_index: Vec<Option<u32>>,
    bit_len: usize,
    word_len: usize,
}

/// A run being grown.
struct Run {
    start: u32,
    end: u32,
    ids: Vec<SignalId>,
}

impl Plan {
    /// The plan of `map`, with `on_demand` outputs kept out of the cyclic write set.
    pub fn new(map: &IoMap, on_demand: &[SignalId]) -> Result<Plan, PlanError> {
        for &id in on_demand {
            let sig = map.get(id).ok_or(PlanError::UnknownSignal(id.index()))?;
            if sig.access != Access::Write {
                return Err(PlanError::NotAnOutput(sig.name.clone()));
            }
        }
        let mut plan = Plan {
            reads: Vec::new(),
            writes: Vec::new(),
            on_demand: Vec::new(),
            members: Vec::new(),
            slots: vec![0; map.len()],
            on_demand_index: vec![None; map.len()],
            bit_len: 0,
            word_len: 0,
        };
        let devices: Vec<(DeviceId, u32)> = map
            .device_ids()
            .filter_map(|d| Some((d, u32::from(map.device_by_id(d)?.max_gap))))
            .collect();
        for &(device, max_gap) in &devices {
            for table in Table::ALL {
                let mut ids: Vec<SignalId> = map
                    .ids()
                    .filter(|&id| {
                        let s = &map[id];
                        s.device == device && s.table == table && s.access == Access::Read
                    })
                    .collect();
                ids.sort_by_key(|&id| map[id].address);
                let function = FunctionCode::read(table);
                for run in runs(map, &ids, max_gap, function.max_quantity()) {
                    let r = plan.add(map, device, function, table, run);
                    plan.reads.push(r);
                }
            }
        }
        for &(device, _) in &devices {
            for table in Table::ALL {
                let Some(function) = FunctionCode::write_multiple(table) else {
                    continue; // a read-only table
                };
                let mut ids: Vec<SignalId> = map
                    .ids()
                    .filter(|&id| {
                        let s = &map[id];
                        s.device == device
                            && s.table == table
                            && s.access == Access::Write
                            && !on_demand.contains(&id)
                    })
                    .collect();
                ids.sort_by_key(|&id| map[id].address);
                for run in runs(map, &ids, 0, function.max_quantity()) {
                    let r = plan.add(map, device, function, table, run);
                    plan.writes.push(r);
                }
            }
        }
        for &id in on_demand {
            if plan.on_demand_index[id.index()].is_some() {
                continue; // named twice
            }
            let sig = &map[id];
            // A validated map has outputs on writable tables only (spec 4.3).
            let Some(function) = FunctionCode::write_multiple(sig.table) else {
                return Err(PlanError::NotAnOutput(sig.name.clone()));
            };
            let span = sig.span();
            let run = Run {
                start: span.start,
                end: span.end,
                ids: vec![id],
            };
            let r = plan.add(map, sig.device, function, sig.table, run);
            plan.on_demand_index[id.index()] = u32::try_from(plan.on_demand.len()).ok();
            plan.on_demand.push(r);
        }
        Ok(plan)
    }

    fn add(
        &mut self,
        map: &IoMap,
        device: DeviceId,
        function: FunctionCode,
        table: Table,
        run: Run,
    ) -> Request {
        // Runs are at most 2000 entries and start within 0..=65535 (see `runs`).
        let quantity = u16::try_from(run.end - run.start).unwrap_or(u16::MAX);
        let address = u16::try_from(run.start).unwrap_or(u16::MAX);
        let len = if table.is_bit() {
            &mut self.bit_len
        } else {
            &mut self.word_len
        };
        let buf_start = *len;
        *len += usize::from(quantity);
        let first = self.members.len();
        for &id in &run.ids {
            let offset = map[id].span().start - run.start;
            self.slots[id.index()] = u32::try_from(buf_start).unwrap_or(u32::MAX) + offset;
            self.members.push(id);
        }
        Request {
            device,
            function,
            table,
            address,
            quantity,
            buf_start: u32::try_from(buf_start).unwrap_or(u32::MAX),
            members: (
                u32::try_from(first).unwrap_or(u32::MAX),
                u32::try_from(self.members.len()).unwrap_or(u32::MAX),
            ),
        }
    }

    /// The read requests of one scan, in device order, then table order.
    pub fn reads(&self) -> &[Request] {
        &self.reads
    }

    /// The cyclic write requests of one scan (coils, then holding registers).
    pub fn writes(&self) -> &[Request] {
        &self.writes
    }

    /// The on-demand write requests, one per on-demand signal.
    pub fn on_demand(&self) -> &[Request] {
        &self.on_demand
    }

    /// The on-demand request of `id`, if `id` was named on demand.
    pub fn on_demand_request(&self, id: SignalId) -> Option<&Request> {
        let i = (*self.on_demand_index.get(id.index())?)?;
        self.on_demand.get(i as usize)
    }

    /// The signals a request serves, in address order.
    pub fn members(&self, request: &Request) -> &[SignalId] {
        self.members.get(request.member_range()).unwrap_or(&[])
    }

    /// Read requests of one table per scan.
    pub fn reads_of(&self, table: Table) -> usize {
        self.reads.iter().filter(|r| r.table == table).count()
    }

    /// Cyclic write requests of one table per scan.
    pub fn writes_of(&self, table: Table) -> usize {
        self.writes.iter().filter(|r| r.table == table).count()
    }

    /// Requests of one scan without on-demand writes (reads + cyclic writes).
    pub fn requests_per_scan(&self) -> usize {
        self.reads.len() + self.writes.len()
    }

    pub(crate) fn member_at(&self, k: usize) -> Option<SignalId> {
        self.members.get(k).copied()
    }

    pub(crate) fn slot(&self, id: SignalId) -> usize {
        self.slots.get(id.index()).copied().unwrap_or(0) as usize
    }

    pub(crate) fn bit_len(&self) -> usize {
        self.bit_len
    }

    pub(crate) fn word_len(&self) -> usize {
        self.word_len
    }
}

/// Greedy runs over `ids` (sorted by address, non-overlapping): extend while the gap is at
/// most `max_gap` and the run stays within `limit` entries.
fn runs(map: &IoMap, ids: &[SignalId], max_gap: u32, limit: u16) -> Vec<Run> {
    let limit = u32::from(limit);
    let mut out: Vec<Run> = Vec::new();
    for &id in ids {
        let span = map[id].span();
        if let Some(cur) = out.last_mut() {
            let gap = span.start.saturating_sub(cur.end);
            if gap <= max_gap && span.end - cur.start <= limit {
                cur.end = cur.end.max(span.end);
                cur.ids.push(id);
                continue;
            }
        }
        out.push(Run {
            start: span.start,
            end: span.end,
            ids: vec![id],
        });
    }
    out
}
