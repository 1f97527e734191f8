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
//! An absolute `f32` counter (`counter = "absolute"`) rises by the float subtraction of its
//! readings; a reading below the one before is refused too (a fall: the meter was reset or
//! the reading is wrong; the account counts it from zero, [`super::Counter::since`]), and its
//! message says it fell.
//!
//! Every reading is compared with the one before it (good or not), so one glitch costs at most
//! the scan of the glitch and the next. Only mapped counters with a `max_rate` are checked for
//! their rise; absolute counters are always checked for a fall.
//!
//! Guarantees: [`CounterCheck::check`] allocates nothing, logs nothing and never panics; the
//! faults are recorded as plain numbers and turned into text only when asked
//! ([`CounterCheck::faults`], after the run). The first refusal of each counter is also handed
//! to the caller as it happens ([`CounterImplausible`], a `Copy` record for the run's events).

use std::fmt;

use serde::Serialize;

use super::{Counter, SIGNALS, SignalKind};
use crate::image::{Image, Quality};
use crate::io_map::{IoMap, Signal, SignalId, WordOrder};

/// One checked counter.
#[derive(Debug, Clone, PartialEq)]
struct Watched {
    id: SignalId,
    name: &'static str,
    unit: String,
    scale: f64,
    decimals: usize,
    /// The map's `max_rate`; infinite for an absolute counter without one (checked for a
    /// fall only).
    max_rate: f64,
    /// An absolute `f32` reading.
    absolute: bool,
    /// A 32-bit counter (whose words could be swapped), with its declared order.
    word_order: Option<WordOrder>,
    /// The last reading: raw counts and plant time (s).
    last: Option<(u32, f64)>,
    refused: u64,
    first: Option<CounterImplausible>,
}

/// The first refused reading of a counter, as [`CounterCheck::check`] finds it: plain
/// numbers, no text (the signal's unit and resolution are in the map).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CounterImplausible {
    /// The signal's io_map name.
    pub signal: &'static str,
    /// Plant time of the reading (s).
    pub at_s: f64,
    /// The increase it showed (engineering units); negative when an absolute reading fell.
    pub increase: f64,
    /// Over this much plant time (s).
    pub over_s: f64,
    /// The signal's `max_rate` (unit per second).
    pub max_rate: f64,
    /// The word order under which the reading would have been plausible, and the increase
    /// it would then have shown.
    pub swapped: Option<(WordOrder, f64)>,
}

impl CounterImplausible {
    /// The rise and, when the other word order would have been plausible, the hint to check
    /// it — the text the run's message and its event share, with the unit and resolution of
    /// the signal in `map` (none when `map` lacks it). Allocates.
    pub fn describe(&self, map: &IoMap) -> String {
        let signal = map.signal(self.signal).and_then(|id| map.get(id));
        let unit = signal.map_or("", |s| s.unit.as_str());
        let decimals = signal.map_or(3, message_decimals);
        let mut text = rise_text(
            self.signal,
            self.increase,
            unit,
            self.over_s,
            self.max_rate,
            decimals,
        );
        if let Some((order, swapped)) = self.swapped {
            text.push_str(&word_order_hint(order.name(), swapped, unit, decimals));
        }
        text
    }
}

/// Decimal places of a counter's numbers in the messages: its resolution.
fn message_decimals(s: &Signal) -> usize {
    s.decimals().unwrap_or(3)
}

/// The refused rise of a counter.
fn rise_text(
    signal: &str,
    increase: f64,
    unit: &str,
    over_s: f64,
    max_rate: f64,
    d: usize,
) -> String {
    if increase < 0.0 {
        let fell = -increase;
        return format!(
            "signal \"{signal}\": implausible counter: its absolute reading fell {fell:.d$} {unit} in {over_s:.3} s (a reset or a wrong reading; counted from zero)"
        );
    }
    format!(
        "signal \"{signal}\": implausible counter: rose {increase:.d$} {unit} in {over_s:.3} s (max_rate {max_rate} {unit}/s)"
    )
}

/// The hint that the other word order would have been plausible.
fn word_order_hint(order: &str, swapped: f64, unit: &str, d: usize) -> String {
    format!(
        "; with word_order = \"{order}\" it would have risen {swapped:.d$} {unit}: check the map's word_order"
    )
}

/// The plausibility check of the mapped counters that have a `max_rate`. Built once per run.
#[derive(Debug, Clone, PartialEq)]
pub struct CounterCheck {
    watched: Vec<Watched>,
}

impl CounterCheck {
    /// The check of `map`'s counters (the process image's [`SignalKind::Counter`] signals
    /// that are mapped and declare `max_rate` or are absolute readings).
    pub fn new(map: &IoMap) -> Self {
        let watched = SIGNALS
            .iter()
            .filter(|spec| spec.kind == SignalKind::Counter)
            .filter_map(|spec| {
                let id = map.signal(spec.name)?;
                let s = map.get(id)?;
                let absolute = s.is_absolute_counter();
                let max_rate = match (s.max_rate, absolute) {
                    (Some(r), _) => r,
                    (None, true) => f64::INFINITY,
                    (None, false) => return None,
                };
                Some(Watched {
                    id,
                    name: spec.name,
                    unit: s.unit.clone(),
                    scale: s.scale,
                    decimals: message_decimals(s),
                    max_rate,
                    absolute,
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
    /// not good). `first` is called with each counter's first refusal of the run (at most
    /// once per counter). No allocation, no panic.
    pub fn check(
        &mut self,
        image: &mut Image,
        now_s: f64,
        mut first: impl FnMut(CounterImplausible),
    ) {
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
            let (scale, absolute) = (w.scale, w.absolute);
            // The increase between two raw readings: wrapping counts, or for an absolute
            // reading the signed float difference (negative when it fell).
            let increase = |now: u32, before: u32| {
                let reading = |raw| Counter {
                    raw,
                    scale,
                    absolute,
                };
                let (now, before) = (reading(now), reading(before));
                now.absolute_change(&before)
                    .unwrap_or_else(|| now.since(&before))
            };
            let rise = increase(raw, before);
            let plausible = |rise: f64| (0.0..=bound).contains(&rise);
            if over_s <= 0.0 || !rise.is_finite() || plausible(rise) {
                continue;
            }
            image.mark_bad(w.id);
            w.refused += 1;
            if w.first.is_none() {
                // The other word order: the two 16-bit halves exchanged (a rotation by 16).
                let swapped = w
                    .word_order
                    .map(|o| {
                        let other = match o {
                            WordOrder::Big => WordOrder::Little,
                            WordOrder::Little => WordOrder::Big,
                        };
                        (other, increase(raw.rotate_left(16), before.rotate_left(16)))
                    })
                    .filter(|&(_, s)| plausible(s));
                let fault = CounterImplausible {
                    signal: w.name,
                    at_s: now_s,
                    increase: rise,
                    over_s,
                    max_rate: w.max_rate,
                    swapped,
                };
                w.first = Some(fault);
                first(fault);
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
                    suggested_word_order: first.swapped.map(|(o, _)| o.name()),
                    swapped_increase: first.swapped.map(|(_, s)| s),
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
            "{}; {} reading(s) refused, their periods not good",
            rise_text(
                self.signal,
                self.first_increase,
                &self.unit,
                self.first_over_s,
                self.max_rate,
                d
            ),
            self.refused_readings
        )?;
        if let (Some(order), Some(swapped)) = (self.suggested_word_order, self.swapped_increase) {
            f.write_str(&word_order_hint(order, swapped, &self.unit, d))?;
        }
        Ok(())
    }
}
