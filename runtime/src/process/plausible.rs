//! Counters that cannot lie: the plausibility check of the process image's counters.
//!
//! A counter's increase between two readings is a difference of raw counts
//! ([`super::Counter::since`]); a reading whose increase exceeds the map's `max_rate`
//! (engineering units per second of plant time) times the plant time since the last reading
//! is not believed: its tag is marked [`Quality::Bad`], so the counter group and the scan's
//! inputs are not good and the decision period is not learned from. The classic cause is a
//! 32-bit counter read in the wrong word order, where every carry into the low word shows as
//! a jump of 65536 counts; when the reading with the words swapped would have been
//! plausible, the fault says so ([`CounterFault`]).
//!
//! Every reading is compared with the one before it (good or not), so one glitch costs at most
//! the scan of the glitch and the next. Only mapped counters with a `max_rate` are checked.
//!
//! Guarantees: [`CounterCheck::check`] allocates nothing, logs nothing and never panics; the
//! faults are recorded as plain numbers and turned into text only when asked
//! ([`CounterCheck::faults`], after the run).

use std::fmt;

use serde::Serialize;

use super::{Counter, SIGNALS, SignalKind};
use crate::image::{Image, Quality};
use crate::io_map::{IoMap, SignalId, WordOrder};

/// One checked counter.
#[derive(Debug, Clone, PartialEq)]
struct Watched {
    id: SignalId,
    name: &'static str,
    unit: String,
    scale: f64,
    decimals: usize,
    max_rate: f64,
    /// A 32-bit counter (whose words could be swapped), with its declared order.
    word_order: Option<WordOrder>,
    /// The last reading: raw counts and plant time (s).
    last: Option<(u32, f64)>,
    refused: u64,
    first: Option<FirstFault>,
}

/// The first refused reading of a counter.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FirstFault {
    at_s: f64,
    increase: f64,
    over_s: f64,
    /// The increase had the words been in the other order, when that one is plausible.
    swapped: Option<f64>,
}

/// The plausibility check of the mapped counters that have a `max_rate`. Built once per run.
#[derive(Debug, Clone, PartialEq)]
pub struct CounterCheck {
    watched: Vec<Watched>,
}

impl CounterCheck {
    /// The check of `map`'s counters (the process image's [`SignalKind::Counter`] signals
    /// that are mapped and declare `max_rate`).
    pub fn new(map: &IoMap) -> Self {
        let watched = SIGNALS
            .iter()
            .filter(|spec| spec.kind == SignalKind::Counter)
            .filter_map(|spec| {
                let id = map.signal(spec.name)?;
                let s = map.get(id)?;
                Some(Watched {
                    id,
                    name: spec.name,
                    unit: s.unit.clone(),
                    scale: s.scale,
                    decimals: s.decimals().unwrap_or(3),
                    max_rate: s.max_rate?,
                    word_order: (s.data_type.width() == 2).then_some(s.word_order),
                    last: None,
                    refused: 0,
                    first: None,
                })
            })
            .collect();
        CounterCheck { watched }
    }

    /// Check this scan's readings in `image` at plant time `now_s`; mark each implausible one
    /// Bad (decoding then makes the counter group, the scan's inputs and the decision period
    /// not good). No allocation, no panic.
    pub fn check(&mut self, image: &mut Image, now_s: f64) {
        for w in &mut self.watched {
            let Some(tag) = image.tag(w.id).filter(|t| t.quality == Quality::Good) else {
                continue;
            };
            let raw = tag.raw;
            let previous = w.last.replace((raw, now_s));
            let Some((before, then_s)) = previous else {
                continue;
            };
            let over_s = now_s - then_s;
            let bound = w.max_rate * over_s;
            let increase = |now: u32, before: u32| {
                Counter {
                    raw: now,
                    scale: w.scale,
                }
                .since(&Counter {
                    raw: before,
                    scale: w.scale,
                })
            };
            let rise = increase(raw, before);
            if over_s <= 0.0 || rise <= bound {
                continue;
            }
            image.mark_bad(w.id);
            w.refused += 1;
            if w.first.is_none() {
                // The other word order: the two 16-bit halves exchanged (a rotation by 16).
                let swapped = w
                    .word_order
                    .map(|_| increase(raw.rotate_left(16), before.rotate_left(16)))
                    .filter(|&s| s <= bound);
                w.first = Some(FirstFault {
                    at_s: now_s,
                    increase: rise,
                    over_s,
                    swapped,
                });
            }
        }
    }

    /// The counters that had readings refused, each with its first refusal (in description
    /// order). Allocates: call after the run.
    pub fn faults(&self) -> Vec<CounterFault> {
        self.watched
            .iter()
            .filter_map(|w| {
                let first = w.first?;
                Some(CounterFault {
                    signal: w.name,
                    unit: w.unit.clone(),
                    decimals: w.decimals,
                    max_rate: w.max_rate,
                    refused_readings: w.refused,
                    first_at_s: first.at_s,
                    first_increase: first.increase,
                    first_over_s: first.over_s,
                    suggested_word_order: first.swapped.and(w.word_order).map(|o| match o {
                        WordOrder::Big => WordOrder::Little.name(),
                        WordOrder::Little => WordOrder::Big.name(),
                    }),
                    swapped_increase: first.swapped,
                })
            })
            .collect()
    }
}

/// A counter whose readings were refused as implausible: the one message of the run about
/// it ([`fmt::Display`]), and its numbers for the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CounterFault {
    /// The signal's io_map name.
    pub signal: &'static str,
    /// Its engineering unit.
    pub unit: String,
    /// Decimal places of its resolution (for the message).
    #[serde(skip)]
    pub decimals: usize,
    /// Its `max_rate` (unit per second).
    pub max_rate: f64,
    /// Readings refused over the run.
    pub refused_readings: u64,
    /// Plant time of the first refusal (s).
    pub first_at_s: f64,
    /// The increase the first refused reading showed (unit).
    pub first_increase: f64,
    /// Over this much plant time (s).
    pub first_over_s: f64,
    /// The word order under which the first refused reading would have been plausible.
    pub suggested_word_order: Option<&'static str>,
    /// The increase in that word order (unit).
    pub swapped_increase: Option<f64>,
}

impl fmt::Display for CounterFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let d = self.decimals;
        write!(
            f,
            "signal \"{}\": implausible counter: rose {:.d$} {} in {:.3} s (max_rate {} {}/s); {} reading(s) refused, their periods not good",
            self.signal,
            self.first_increase,
            self.unit,
            self.first_over_s,
            self.max_rate,
            self.unit,
            self.refused_readings
        )?;
        if let (Some(order), Some(swapped)) = (self.suggested_word_order, self.swapped_increase) {
            write!(
                f,
                "; with word_order = \"{order}\" it would have risen {swapped:.d$} {}: check the map's word_order",
                self.unit
            )?;
        }
        Ok(())
    }
}
