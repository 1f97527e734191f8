//! The vacuum pumps' hybrid conveying behaviour (paper section 5.2, last paragraph; the
//! f_vac terms of eq. 27–30).
//!
//! After switch-on a pump first evacuates its line for `d` seconds with no flow (energy is
//! spent). Then it conveys with a flow that is a polynomial in the time τ since conveying
//! began, until its internal container (capacity `C`) is full: the flow then drops to zero
//! while the pump still draws power. When it is switched off, the flap discharges the whole
//! internal container into the downstream buffer at once (what does not fit spills, counted
//! by the plant). Conveying is also limited by what the source mini hopper holds.
//!
//! ## The curve and its derivation
//!
//! Flow `q(τ) = f·(k0 + k2·τ²)` L/s, so the conveyed volume is the cubic
//! `V(τ) = f·(k0·τ + k2·τ³/3)` (integrated in closed form, so a phase boundary or the full
//! point inside an integration step costs nothing in accuracy). From the lab's published
//! figures — evacuation `d`, average conveying rate `q̄`, on-time `T` at which the container
//! is full (pump 1: 0.567 s, 0.53 L/s, 4.575 s; pump 2: 0.979 s, 0.373 L/s, 9.5 s) — and an
//! assumed start ratio `s = q(0)/q̄` (default 0.5: the flow rises as the conveying line fills
//! with air flow):
//!
//! * conveying time `Tc = T − d` (pump 1: 4.008 s; pump 2: 8.521 s);
//! * capacity `C = q̄·Tc` (pump 1: 2.124 24 L; pump 2: 3.178 333 L), so the average over the
//!   conveying phase is exactly `q̄`;
//! * `k0 = s·q̄`, and `V(Tc) = C` gives `k2 = 3(1 − s)·q̄ / Tc²`
//!   (pump 1: k0 = 0.265 L/s, k2 = 0.049 489 L/s³; pump 2: k0 = 0.1865, k2 = 0.007 706),
//!   i.e. the flow rises from `s·q̄` to `(3 − 2s)·q̄` (0.265 → 1.06 L/s for pump 1).
//!
//! The flow factor `f` (drift) scales the flow but not the container, so the container is full
//! after `d + τ_f` with `V(τ_f) = C`, found by [`PumpCurve::full_after_s`] (bisection; never in
//! the hot path).
//!
//! ## The direct model ([`PumpModel::Direct`])
//!
//! The lab's open model's kind of pump (selected by the scenario's `pump_model`): after the
//! same evacuation time `d` it conveys at the constant rate `f·q̄` while on, straight into the
//! buffer below, with no container and nothing discharged at switch-off
//! ([`VacuumPump::step_direct`]); a cycle of on-time `T` moves `f·q̄·(T − d)` if the source
//! holds enough. The container model's `T` (full time) and `s` play no part in it.
//!
//! Guarantees: with `0 ≤ s ≤ 1` the flow is non-negative and non-decreasing, so the transported
//! volume over any step is non-negative; nothing here allocates or panics.

use serde::Deserialize;

use crate::params::Params;

/// Which kind of vacuum pump the plant has (the scenario's `pump_model`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PumpModel {
    /// Evacuation, then the rising curve into an internal container that the flap
    /// discharges into the buffer below at switch-off (the module header; the default).
    #[default]
    Container,
    /// Evacuation, then a constant rate `f·q̄` straight into the buffer below while on.
    Direct,
}

/// The conveying curve of one vacuum pump, derived from its published figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PumpCurve {
    /// Evacuation time after switch-on with no flow (s).
    pub evacuation_s: f64,
    /// Constant flow coefficient k0 (L/s), before the flow factor.
    pub k0: f64,
    /// Quadratic flow coefficient k2 (L/s³), before the flow factor.
    pub k2: f64,
    /// Internal container capacity C (L).
    pub capacity_l: f64,
    /// Flow factor f (1 = nominal).
    pub flow_factor: f64,
    /// Average conveying rate q̄ (L/s), before the flow factor: the direct model's rate.
    pub average_flow_l_per_s: f64,
}

impl PumpCurve {
    /// The curve from the published figures (see the module header).
    pub fn from_figures(
        evacuation_s: f64,
        average_flow_l_per_s: f64,
        full_after_s: f64,
        start_ratio: f64,
        flow_factor: f64,
    ) -> PumpCurve {
        let tc = full_after_s - evacuation_s;
        PumpCurve {
            evacuation_s,
            k0: start_ratio * average_flow_l_per_s,
            k2: 3.0 * (1.0 - start_ratio) * average_flow_l_per_s / (tc * tc),
            capacity_l: average_flow_l_per_s * tc,
            flow_factor,
            average_flow_l_per_s,
        }
    }

    /// Vacuum pump 1's curve from `params`.
    pub fn vacuum_pump_1(p: &Params) -> PumpCurve {
        PumpCurve::from_figures(
            p.vacuum_pump_1_evacuation_s,
            p.vacuum_pump_1_average_flow_l_per_s,
            p.vacuum_pump_1_full_after_s,
            p.vacuum_pump_flow_start_ratio,
            p.vacuum_pump_1_flow_factor,
        )
    }

    /// Vacuum pump 2's curve from `params`.
    pub fn vacuum_pump_2(p: &Params) -> PumpCurve {
        PumpCurve::from_figures(
            p.vacuum_pump_2_evacuation_s,
            p.vacuum_pump_2_average_flow_l_per_s,
            p.vacuum_pump_2_full_after_s,
            p.vacuum_pump_flow_start_ratio,
            p.vacuum_pump_2_flow_factor,
        )
    }

    /// Potential flow (L/s) at on-time `t` (since switch-on), ignoring the container and the
    /// source: 0 during evacuation.
    pub fn flow_l_per_s(&self, t: f64) -> f64 {
        let tau = t - self.evacuation_s;
        if tau < 0.0 {
            0.0
        } else {
            self.flow_factor * (self.k0 + self.k2 * tau * tau)
        }
    }

    /// Potential conveyed volume (L) from switch-on to on-time `t`, ignoring the container
    /// and the source: `f·V(max(t − d, 0))`.
    pub fn conveyed_l(&self, t: f64) -> f64 {
        let tau = (t - self.evacuation_s).max(0.0);
        self.flow_factor * tau * (self.k0 + self.k2 * tau * tau * (1.0 / 3.0))
    }

    /// The direct model's potential conveyed volume (L) from switch-on to on-time `t`,
    /// ignoring the source: `f·q̄·max(t − d, 0)`.
    pub fn direct_conveyed_l(&self, t: f64) -> f64 {
        self.flow_factor * self.average_flow_l_per_s * (t - self.evacuation_s).max(0.0)
    }

    /// On-time (s) after which the container is full when the source never runs dry;
    /// infinite if the pump cannot convey (flow factor 0).
    pub fn full_after_s(&self) -> f64 {
        if self.flow_factor <= 0.0 || (self.k0 <= 0.0 && self.k2 <= 0.0) {
            return f64::INFINITY;
        }
        let mut hi = self.evacuation_s + 1.0;
        while self.conveyed_l(hi) < self.capacity_l {
            hi = self.evacuation_s + 2.0 * (hi - self.evacuation_s);
        }
        let mut lo = self.evacuation_s;
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if self.conveyed_l(mid) < self.capacity_l {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        hi
    }
}

/// The state of one vacuum pump.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VacuumPump {
    /// Running (commanded on during the last step).
    pub on: bool,
    /// Steps since switch-on.
    pub on_steps: u64,
    /// Time since switch-on (s): `on_steps × dt`, computed from the count so that on-times
    /// aligned to different step sizes agree exactly.
    pub on_time_s: f64,
    /// Material in the internal container (L); always 0 for the direct model.
    pub content_l: f64,
    /// The container is full: no flow until the next discharge.
    pub full: bool,
    /// Litres drawn from the source since switch-on (both models; for the container model
    /// the container's content). Evaluation only: what the current cycle has moved so far.
    pub cycle_conveyed_l: f64,
}

impl VacuumPump {
    /// Advance one step of `dt` with the pump commanded `on`.
    ///
    /// Returns `(conveyed, discharged)`: litres drawn from the source (at most
    /// `source_l`) into the container, and litres released by the flap on switch-off
    /// (for the caller to put into the downstream buffer).
    #[inline]
    pub fn step(&mut self, curve: &PumpCurve, on: bool, dt: f64, source_l: f64) -> (f64, f64) {
        if !on {
            let discharged = self.content_l;
            *self = VacuumPump::default();
            return (0.0, discharged);
        }
        let (t0, t1) = self.advance_on(dt);
        if self.full || t1 <= curve.evacuation_s {
            return (0.0, 0.0);
        }
        let potential = curve.conveyed_l(t1) - curve.conveyed_l(t0);
        let room = (curve.capacity_l - self.content_l).max(0.0);
        let possible = potential.min(source_l).max(0.0);
        let moved = if possible >= room {
            self.full = true;
            room
        } else {
            possible
        };
        self.content_l += moved;
        self.cycle_conveyed_l += moved;
        (moved, 0.0)
    }

    /// Advance one step of `dt` as a [`PumpModel::Direct`] pump commanded `on`.
    ///
    /// Returns the litres drawn from the source (at most `source_l`), for the caller to put
    /// straight into the downstream buffer. Switched off, the pump resets and moves nothing.
    #[inline]
    pub fn step_direct(&mut self, curve: &PumpCurve, on: bool, dt: f64, source_l: f64) -> f64 {
        if !on {
            *self = VacuumPump::default();
            return 0.0;
        }
        let (t0, t1) = self.advance_on(dt);
        if t1 <= curve.evacuation_s {
            return 0.0;
        }
        let potential = curve.direct_conveyed_l(t1) - curve.direct_conveyed_l(t0);
        let moved = potential.min(source_l).max(0.0);
        self.cycle_conveyed_l += moved;
        moved
    }

    /// Count one more step on; returns the on-time at its start and end (s).
    #[inline]
    fn advance_on(&mut self, dt: f64) -> (f64, f64) {
        if !self.on {
            self.on = true;
            self.on_steps = 0;
        }
        let t0 = self.on_steps as f64 * dt;
        self.on_steps += 1;
        let t1 = self.on_steps as f64 * dt;
        self.on_time_s = t1;
        (t0, t1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn published_figures_are_reproduced() {
        let p = Params::default();
        // (curve, d, q̄, T, C hand-computed = q̄·(T − d))
        for (c, d, q, t, cap) in [
            (
                PumpCurve::vacuum_pump_1(&p),
                0.567,
                0.53,
                4.575,
                0.53 * 4.008,
            ),
            (
                PumpCurve::vacuum_pump_2(&p),
                0.979,
                0.373,
                9.5,
                0.373 * 8.521,
            ),
        ] {
            assert!((c.capacity_l - cap).abs() < 1e-12);
            assert!((c.conveyed_l(t) - cap).abs() < 1e-12);
            assert!((c.full_after_s() - t).abs() < 1e-9);
            assert_eq!(c.conveyed_l(d), 0.0);
            assert_eq!(c.flow_l_per_s(d - 1e-9), 0.0);
            // Average over the conveying phase is q̄; start flow s·q̄, end flow (3 − 2s)·q̄.
            assert!((c.conveyed_l(t) / (t - d) - q).abs() < 1e-12);
            assert!((c.flow_l_per_s(d) - 0.5 * q).abs() < 1e-12);
            assert!((c.flow_l_per_s(t) - 2.0 * q).abs() < 1e-12);
        }
        let c = PumpCurve::vacuum_pump_1(&p);
        assert!((c.k0 - 0.265).abs() < 1e-12);
        assert!((c.k2 - 1.5 * 0.53 / (4.008 * 4.008)).abs() < 1e-12);
    }

    #[test]
    fn faster_flow_fills_sooner() {
        let p = Params {
            vacuum_pump_1_flow_factor: 1.3,
            ..Params::default()
        };
        let c = PumpCurve::vacuum_pump_1(&p);
        let t = c.full_after_s();
        assert!(t < 4.575 && t > 0.567);
        assert!((c.conveyed_l(t) - c.capacity_l).abs() < 1e-9);
    }
}
