//! Optional signals that are mapped but never good: the program falls back to what it does
//! without them rather than staying blind.
//!
//! An optional signal (class [`Class::Optional`]) counts in [`ProcessInputs::all_good`] when
//! it is mapped, so one stuck Bad (a wrong address the device refuses, a broken sensor)
//! would keep every scan not good for the whole run: the learner would never learn and the
//! episodes would never count. [`Fallback`] watches every mapped optional input field (the
//! counter groups aside: a group has one quality flag for all its members); one that is not
//! good on every scan with communication for a whole episode (from a scan to the scan
//! `episode_s` of plant time later, both included: 15 s by default, the episode length the
//! scan already accounts) is **demoted**: from that scan on the
//! binding reads it as unmapped (its `else` value, good), so neither `all_good` nor the
//! control program depends on it any more. What the program then does is the signal's
//! "Unmapped:" text in the description ([`SignalSpec::without`]), e.g. a running feedback
//! "no feedback, not monitored". Each demotion is handed to the caller once ([`Demoted`],
//! for the run's events) and listed in the run's report.
//!
//! A demoted signal stays demoted for the rest of the run, even if it would read good again:
//! a signal that comes and goes would switch the program's behaviour back and forth (a
//! discrepancy monitor on and off), and it is no longer read to know. Mending the wiring or
//! the map and starting a new run brings it back.
//!
//! Never demoted: a required or lockstep signal (it keeps the scan not good and the
//! interlocks act on it), a reported one (it never gates the scan), and an optional signal
//! the controller as configured needs ([`crate::control::Controller::needs`]): without it
//! that controller has nothing to fall back to. A scan without communication says nothing
//! about a signal: it restarts the span.
//!
//! Guarantees: [`Fallback::observe`] allocates nothing, logs nothing and never panics; the
//! list of demotions is built only when asked ([`Fallback::demoted`], after the run).

use std::fmt;

use serde::Serialize;

use super::{Binding, Class, INPUT_FIELDS, ProcessInputs, SIGNALS, SignalSpec};
use crate::io_map::IoMap;

/// Tolerance on the episode span, for plant times that are sums of scan cycles (s).
const SPAN_TOLERANCE_S: f64 = 1e-9;

/// One demoted optional signal: plain, `Copy` data for the run's event and report; its
/// [`fmt::Display`] is the line of the run's summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Demoted {
    /// The signal's io_map name.
    pub signal: &'static str,
    /// Its field in [`ProcessInputs`].
    pub field: &'static str,
    /// The scan that demoted it (index, 0-based).
    pub scan: u64,
    /// Plant time of the first of its not-good scans (s).
    pub not_good_since_s: f64,
    /// Plant time of the scan that demoted it (s).
    pub demoted_at_s: f64,
    /// What the program does without it, for the rest of the run (the description's
    /// "Unmapped:" text).
    pub without: &'static str,
}

impl fmt::Display for Demoted {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "optional signal {} not good for an episode since {:.2} s: read as unmapped from {:.2} s to the end of the run ({})",
            self.signal, self.not_good_since_s, self.demoted_at_s, self.without
        )
    }
}

/// One watched signal.
#[derive(Debug, Clone, PartialEq)]
struct Watch {
    /// Its index in [`SIGNALS`] (and among the input fields).
    index: usize,
    spec: &'static SignalSpec,
    /// Plant time of the first scan of its current not-good span.
    since_s: Option<f64>,
    demoted: Option<Demoted>,
}

/// The watch over a map's optional input signals. See the module header. Built once per run.
#[derive(Debug, Clone, PartialEq)]
pub struct Fallback {
    episode_s: f64,
    watched: Vec<Watch>,
}

impl Fallback {
    /// The watch over `map`'s mapped optional input fields, demoting after `episode_s` of
    /// plant time not good, except the signals named in `keep` (the controller's needs).
    pub fn new(map: &IoMap, episode_s: f64, keep: &[&str]) -> Self {
        let watched = SIGNALS
            .iter()
            .take(INPUT_FIELDS)
            .enumerate()
            .filter(|(_, spec)| spec.class == Class::Optional)
            .filter(|(_, spec)| map.signal(spec.name).is_some() && !keep.contains(&spec.name))
            .map(|(index, spec)| Watch {
                index,
                spec,
                since_s: None,
                demoted: None,
            })
            .collect();
        Fallback { episode_s, watched }
    }

    /// Observe this scan's decoded `inputs` (before a comm-lost scan distrusts them) at plant
    /// time `now_s`; demote, in `binding`, each watched signal not good for a whole episode,
    /// handing it to `demoted`. Returns whether one was demoted at this scan: decode again
    /// to read it as unmapped already. No allocation, no panic.
    pub fn observe(
        &mut self,
        inputs: &ProcessInputs,
        comm_lost: bool,
        scan: u64,
        now_s: f64,
        binding: &mut Binding,
        mut demoted: impl FnMut(Demoted),
    ) -> bool {
        let goods = inputs.field_goods();
        let mut any = false;
        for w in self.watched.iter_mut().filter(|w| w.demoted.is_none()) {
            let good = goods.get(w.index).copied().unwrap_or(true);
            if comm_lost || good {
                w.since_s = None;
                continue;
            }
            let since_s = *w.since_s.get_or_insert(now_s);
            if now_s - since_s + SPAN_TOLERANCE_S < self.episode_s {
                continue;
            }
            binding.unbind_field(w.index);
            let d = Demoted {
                signal: w.spec.name,
                field: w.spec.field,
                scan,
                not_good_since_s: since_s,
                demoted_at_s: now_s,
                without: w.spec.without().unwrap_or(""),
            };
            w.demoted = Some(d);
            demoted(d);
            any = true;
        }
        any
    }

    /// The signals demoted so far, in description order. Allocates: call after the run.
    pub fn demoted(&self) -> Vec<Demoted> {
        self.watched.iter().filter_map(|w| w.demoted).collect()
    }
}
