//! The updater: once per scan period it reads the scan's latest snapshot (never waiting for
//! the scan: a torn read is skipped and retried at the next tick) and writes the variables
//! whose value, status or read time changed into the address space, which notifies the
//! monitored items on them. So a subscription sees every published scan while the updater
//! keeps up, and the latest one when it does not.
//!
//! Each DataValue: the value, the status code (a tag's quality, see
//! [`super::values::tag_status`]), the SourceTimestamp (a good tag's read time converted to
//! wall time; for an uncertain or bad tag and for computed variables, the time the snapshot
//! that showed it was read) and the ServerTimestamp (now). Nothing here panics.

use std::sync::Arc;
use std::time::Duration;

use opcua::server::SubscriptionCache;
use opcua::server::node_manager::memory::SimpleNodeManager;
use opcua::types::{DataValue, DateTime, StatusCode, Variant};
use runtime::snapshot::{Snapshot, SnapshotView};

use super::space::{Published, Source};
use super::values::{Scalar, WallClock, tag_status};

/// What was last written to a variable.
#[derive(Debug, Clone, Copy)]
struct Sample {
    value: Scalar,
    status: StatusCode,
    /// A tag's read time (monotonic ns); 0 for computed variables.
    time_ns: u64,
}

impl Sample {
    fn same(&self, other: &Sample) -> bool {
        self.value.same(other.value) && self.status == other.status && self.time_ns == other.time_ns
    }
}

/// The updater's state: the variables, what each was last given, and the view it reads
/// snapshots into (allocated once).
pub struct Updater {
    published: Vec<Published>,
    last: Vec<Option<Sample>>,
    view: SnapshotView,
    snapshot: Arc<Snapshot>,
    clock: WallClock,
    sequence: u64,
}

impl Updater {
    /// An updater of `published` from `snapshot`, timestamps converted by `clock`.
    pub fn new(published: Vec<Published>, snapshot: Arc<Snapshot>, clock: WallClock) -> Updater {
        Updater {
            last: vec![None; published.len()],
            view: SnapshotView::new(&snapshot),
            published,
            snapshot,
            clock,
            sequence: 0,
        }
    }

    /// Every `period`: write what changed in the latest snapshot. Returns only on an error
    /// of the address space (a node the builder made is missing).
    pub async fn run(
        mut self,
        nodes: Arc<SimpleNodeManager>,
        subscriptions: Arc<SubscriptionCache>,
        period: Duration,
    ) -> StatusCode {
        let mut tick = tokio::time::interval(period);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut changes: Vec<(usize, DataValue)> = Vec::with_capacity(self.published.len());
        loop {
            tick.tick().await;
            self.changes(&mut changes);
            if changes.is_empty() {
                continue;
            }
            let published = &self.published;
            let values = changes
                .drain(..)
                .map(|(i, value)| (&published[i].id, None, value));
            if let Err(status) = nodes.set_values(&subscriptions, values) {
                return status;
            }
        }
    }

    /// Append to `out` the variables (indices into the published ones) that changed since
    /// the last call, with their new values: none when the scan published nothing new or
    /// the read was torn.
    fn changes(&mut self, out: &mut Vec<(usize, DataValue)>) {
        if self.snapshot.sequence() == self.sequence || !self.snapshot.read_into(&mut self.view) {
            return;
        }
        self.sequence = self.view.sequence;
        let now = DateTime::now();
        for (i, (published, last)) in self.published.iter().zip(self.last.iter_mut()).enumerate() {
            let sample = sample(&self.view, published.source);
            if last.is_some_and(|l| l.same(&sample)) {
                continue;
            }
            *last = Some(sample);
            let source_timestamp = match published.source {
                Source::Signal { .. } if sample.time_ns == 0 => None,
                Source::Signal { .. } if sample.status == StatusCode::Good => {
                    Some(self.clock.date_time(sample.time_ns))
                }
                // Uncertain or bad: when the status was recognised (OPC UA Part 4, the
                // DataValue's SourceTimestamp), not the last good read the tag's time still
                // holds. (The stack also holds back a change whose source timestamp is less
                // than a sampling interval after the last one.)
                Source::Signal { .. } | Source::Field { .. } => Some(now),
            };
            out.push((
                i,
                DataValue {
                    value: Some(Variant::from(sample.value)),
                    status: Some(sample.status),
                    source_timestamp,
                    server_timestamp: Some(now),
                    ..DataValue::default()
                },
            ));
        }
    }
}

/// A variable's value in `view`.
fn sample(view: &SnapshotView, source: Source) -> Sample {
    match source {
        Source::Signal { index, bit } => match view.tags.get(index) {
            Some(tag) => Sample {
                value: if bit {
                    Scalar::Boolean(tag.value != 0.0)
                } else {
                    Scalar::Double(tag.value)
                },
                status: tag_status(tag),
                time_ns: tag.time_ns,
            },
            // The snapshot was made from the same map: every signal has its tag.
            None => Sample {
                value: Scalar::Double(f64::NAN),
                status: StatusCode::BadInternalError,
                time_ns: 0,
            },
        },
        Source::Field { field, index } => match (field.read)(view, index) {
            Some(value) => Sample {
                value,
                status: StatusCode::Good,
                time_ns: 0,
            },
            None => Sample {
                value: field.kind.placeholder(),
                status: field.absent,
                time_ns: 0,
            },
        },
    }
}
