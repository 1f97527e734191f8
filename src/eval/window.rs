//! Statistics over episodes: windows at the end of a run, energy per litre, spread over
//! seeds, trailing and rolling means.
//!
//! Conventions: a mean over no rows is 0 (the sum over a count of at least one); energy per
//! litre of no volume is `NaN`; trailing means skip non-finite values; no function panics.

use runtime::episode::EpisodeRecord;
use serde::Serialize;

/// The last `n` rows (all of them when there are fewer).
pub fn tail<T>(rows: &[T], n: usize) -> &[T] {
    &rows[rows.len().saturating_sub(n)..]
}

/// Mean of `f` over `rows` (0 for none).
pub fn mean<T>(rows: &[T], f: impl Fn(&T) -> f64) -> f64 {
    rows.iter().map(f).sum::<f64>() / rows.len().max(1) as f64
}

/// Energy per litre (J/L) of `energy_kj` over `volume_l`; `NaN` when nothing was delivered.
pub fn j_per_l(energy_kj: f64, volume_l: f64) -> f64 {
    if volume_l > 0.0 {
        energy_kj * 1000.0 / volume_l
    } else {
        f64::NAN
    }
}

/// Mean and standard deviation over seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for one seed).
    pub sd: f64,
}

impl Stat {
    /// The mean and sample standard deviation (divisor `n − 1`) of `xs`; 0 and 0 for none.
    pub fn of(xs: &[f64]) -> Stat {
        let n = xs.len().max(1) as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = if xs.len() > 1 {
            xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)
        } else {
            0.0
        };
        Stat {
            mean,
            sd: var.sqrt(),
        }
    }
}

/// At each index `i`, the mean of the finite values among `xs[i + 1 − n ..= i]` (fewer at
/// the start); `None` where there is none. An episode is shorter than the plant's
/// fill-and-drain cycles, so single episodes swing; the trailing mean shows the trend.
pub fn trailing_means(xs: &[f64], n: usize) -> Vec<Option<f64>> {
    (0..xs.len())
        .map(|i| {
            let window = &xs[(i + 1).saturating_sub(n.max(1))..=i];
            let (sum, count) = window
                .iter()
                .filter(|x| x.is_finite())
                .fold((0.0, 0usize), |(s, c), &x| (s + x, c + 1));
            (count > 0).then(|| sum / count as f64)
        })
        .collect()
}

/// Energy per litre over each run of `n` consecutive points `(episode, energy kJ, volume L)`,
/// labelled with the run's first episode: `1000 · Σ energy / Σ volume`. Only whole runs.
pub fn rolling_j_per_l(points: &[(u32, f64, f64)], n: usize) -> Vec<(u32, f64)> {
    points
        .windows(n.max(1))
        .map(|w| {
            let energy: f64 = w.iter().map(|p| p.1).sum();
            let volume: f64 = w.iter().map(|p| p.2).sum();
            (w[0].0, j_per_l(energy, volume))
        })
        .collect()
}

/// The first label of `rolling` from which every later value satisfies `ok` (None when the
/// last one does not).
pub fn holds_from(rolling: &[(u32, f64)], ok: impl Fn(f64) -> bool) -> Option<u32> {
    let mut first = None;
    for &(label, x) in rolling.iter().rev() {
        if !ok(x) {
            break;
        }
        first = Some(label);
    }
    first
}

/// Means per episode over the last episodes of a run, on the basis of `ecoscan train`'s
/// summary: the device's total energy (every actuator, the rotary feeder included, electrical
/// and instrument air), and energy per litre corrected for the change of stock over the
/// window, against the plant's energy limit.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct WindowMeans {
    /// Episodes averaged.
    pub episodes: usize,
    /// Total energy per episode, all actuators (kJ).
    pub energy_kj: f64,
    /// Total energy per episode corrected for the change of visible stock (kJ).
    pub energy_corrected_kj: f64,
    /// Volume delivered per episode (L).
    pub volume_l: f64,
    /// Spill per episode (L).
    pub spill_l: f64,
    /// Shortfall per episode (L).
    pub shortfall_l: f64,
    /// Corrected energy per litre delivered (J/L).
    pub energy_j_per_l: f64,
    /// `energy_j_per_l` over the plant's energy limit.
    pub vs_limit: f64,
    /// Bound of the correction's error (fraction of `energy_j_per_l`): the stock no sensor
    /// shows, full at one end of the window and empty at the other.
    pub unseen_stock_bound: f64,
    /// Reward per episode (eq. 35).
    pub reward: f64,
}

impl WindowMeans {
    /// The last `window` of `records`. `embodied_kj[k]` is the stock's embodied energy at
    /// the end of episode `k` (index 0: at the start of the run); without both ends of the
    /// window there, no correction is made. `unseen_kj` is the most energy the unmeasured
    /// stock can embody.
    pub fn of(
        records: &[EpisodeRecord],
        embodied_kj: &[f64],
        window: usize,
        limit_j_per_l: f64,
        unseen_kj: f64,
    ) -> WindowMeans {
        let tail = tail(records, window);
        let first = records.len() - tail.len();
        let n = tail.len().max(1) as f64;
        let energy = tail.iter().map(|r| r.energy_total_kj).sum::<f64>();
        let volume = tail.iter().map(|r| r.volume_l).sum::<f64>();
        let stock_change_kj = match (embodied_kj.get(first), embodied_kj.get(records.len())) {
            (Some(start), Some(end)) => start - end,
            _ => 0.0,
        };
        let corrected = energy + stock_change_kj;
        let energy_j_per_l = j_per_l(corrected, volume);
        WindowMeans {
            episodes: tail.len(),
            energy_kj: energy / n,
            energy_corrected_kj: corrected / n,
            volume_l: volume / n,
            spill_l: mean(tail, |r| r.spill_l),
            shortfall_l: mean(tail, |r| r.shortfall_l),
            energy_j_per_l,
            vs_limit: energy_j_per_l / limit_j_per_l,
            unseen_stock_bound: if corrected > 0.0 {
                unseen_kj / corrected
            } else {
                f64::NAN
            },
            reward: mean(tail, |r| r.reward),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tolerance of the figures below (relative; the inputs are exact binary fractions
    /// where possible, so most agree to the last bit).
    const REL: f64 = 1e-12;

    fn close(a: f64, b: f64) -> bool {
        (a.is_nan() && b.is_nan()) || (a - b).abs() <= REL * b.abs().max(1.0)
    }

    #[test]
    fn energy_per_litre_table() {
        // (kJ, L, J/L)
        let cases = [
            (1.0, 1.0, 1000.0),
            (6.2694, 1.5, 4179.6),
            (0.0, 2.0, 0.0),
            (-1.5, 0.5, -3000.0),
            (5.0, 0.0, f64::NAN),
            (5.0, -1.0, f64::NAN),
        ];
        for (kj, l, expected) in cases {
            let got = j_per_l(kj, l);
            assert!(close(got, expected), "{kj} kJ / {l} L: {got} vs {expected}");
        }
    }

    #[test]
    fn tail_and_mean_table() {
        let xs = [1.0, 2.0, 3.0, 4.0];
        // (window, tail, mean of the tail)
        let cases: [(usize, &[f64], f64); 4] = [
            (0, &[], 0.0),
            (1, &[4.0], 4.0),
            (3, &[2.0, 3.0, 4.0], 3.0),
            (10, &[1.0, 2.0, 3.0, 4.0], 2.5),
        ];
        for (n, expected, m) in cases {
            let t = tail(&xs, n);
            assert_eq!(t, expected, "tail {n}");
            assert!(close(mean(t, |x| *x), m), "mean of tail {n}");
        }
    }

    #[test]
    fn stat_table() {
        // (values, mean, sample sd)
        let cases: [(&[f64], f64, f64); 4] = [
            (&[], 0.0, 0.0),
            (&[7.0], 7.0, 0.0),
            (&[1.0, 3.0], 2.0, std::f64::consts::SQRT_2),
            (
                &[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0],
                5.0,
                (32.0f64 / 7.0).sqrt(),
            ),
        ];
        for (xs, m, sd) in cases {
            let s = Stat::of(xs);
            assert!(close(s.mean, m) && close(s.sd, sd), "{xs:?}: {s:?}");
        }
    }

    #[test]
    fn trailing_means_table() {
        let nan = f64::NAN;
        // (values, window, trailing means)
        type Case<'a> = (&'a [f64], usize, &'a [Option<f64>]);
        let cases: [Case; 5] = [
            (&[], 3, &[]),
            (
                &[1.0, 2.0, 3.0, 4.0],
                1,
                &[Some(1.0), Some(2.0), Some(3.0), Some(4.0)],
            ),
            (
                &[1.0, 2.0, 3.0, 4.0],
                2,
                &[Some(1.0), Some(1.5), Some(2.5), Some(3.5)],
            ),
            (
                &[1.0, 2.0, 3.0, 4.0],
                0,
                &[Some(1.0), Some(2.0), Some(3.0), Some(4.0)],
            ),
            (
                &[nan, 2.0, nan, nan, 6.0],
                2,
                &[None, Some(2.0), Some(2.0), None, Some(6.0)],
            ),
        ];
        for (xs, n, expected) in cases {
            let got = trailing_means(xs, n);
            assert_eq!(got.len(), expected.len(), "{xs:?} over {n}");
            for (g, e) in got.iter().zip(expected) {
                match (g, e) {
                    (Some(g), Some(e)) => assert!(close(*g, *e), "{xs:?} over {n}: {got:?}"),
                    (None, None) => {}
                    _ => panic!("{xs:?} over {n}: {got:?}"),
                }
            }
        }
    }

    #[test]
    fn rolling_energy_per_litre_and_settling() {
        // Episodes 1..=6: 4 kJ per litre, then 2 kJ per litre from episode 4 on.
        let points: Vec<(u32, f64, f64)> = (1..=6)
            .map(|e| (e, if e < 4 { 4.0 } else { 2.0 }, 1.0))
            .collect();
        let rolling = rolling_j_per_l(&points, 2);
        let expected = [
            (1, 4000.0),
            (2, 4000.0),
            (3, 3000.0),
            (4, 2000.0),
            (5, 2000.0),
        ];
        assert_eq!(rolling.len(), expected.len());
        for (&(e, x), (ee, xe)) in rolling.iter().zip(expected) {
            assert_eq!(e, ee);
            assert!(close(x, xe), "window from {e}: {x} vs {xe}");
        }
        assert!(rolling_j_per_l(&points, 7).is_empty(), "no whole window");
        assert_eq!(holds_from(&rolling, |x| x <= 2000.0 * 1.02), Some(4));
        assert_eq!(holds_from(&rolling, |x| x <= 3000.0), Some(3));
        assert_eq!(holds_from(&rolling, |x| x > 5000.0), None);
        assert_eq!(holds_from(&rolling, |_| true), Some(1));
        // No volume: undefined, and never within a bound.
        let dry = rolling_j_per_l(&[(1, 1.0, 0.0), (2, 1.0, 0.0)], 2);
        assert!(dry[0].1.is_nan());
        assert_eq!(holds_from(&dry, |x| x <= 1e9), None);
    }

    fn record(energy_total_kj: f64, volume_l: f64) -> EpisodeRecord {
        EpisodeRecord {
            energy_total_kj,
            volume_l,
            spill_l: 0.25,
            shortfall_l: 0.5,
            reward: -2.0,
            ..EpisodeRecord::default()
        }
    }

    #[test]
    fn window_means_correct_for_the_stock_drawn_over_the_window() {
        // Three episodes of 6 kJ and 1.5 L; the stock's embodied energy falls by 0.5 kJ over
        // the last two (index k: the end of episode k, 0 the start).
        let records = [record(6.0, 1.5), record(6.0, 1.5), record(6.0, 1.5)];
        let embodied = [10.0, 9.0, 9.0, 8.5];
        let w = WindowMeans::of(&records, &embodied, 2, 4000.0, 2.0);
        // (figure, got, expected)
        let cases = [
            ("energy", w.energy_kj, 6.0),
            ("corrected", w.energy_corrected_kj, 6.25),
            ("volume", w.volume_l, 1.5),
            ("spill", w.spill_l, 0.25),
            ("shortfall", w.shortfall_l, 0.5),
            ("J/L", w.energy_j_per_l, 12.5 * 1000.0 / 3.0),
            ("x limit", w.vs_limit, 12.5 / 3.0 / 4.0),
            ("unseen", w.unseen_stock_bound, 2.0 / 12.5),
            ("reward", w.reward, -2.0),
        ];
        assert_eq!(w.episodes, 2);
        for (what, got, expected) in cases {
            assert!(close(got, expected), "{what}: {got} vs {expected}");
        }
        // A window longer than the run takes the whole run, corrected from its start.
        let all = WindowMeans::of(&records, &embodied, 10, 4000.0, 2.0);
        assert_eq!(all.episodes, 3);
        assert!(close(all.energy_corrected_kj, 19.5 / 3.0));
        // Without the window's ends in the stock series: no correction.
        let bare = WindowMeans::of(&records, &embodied[..2], 2, 4000.0, 2.0);
        assert!(close(bare.energy_corrected_kj, 6.0));
        // No episodes: zeros, and energy per litre undefined.
        let none = WindowMeans::of(&[], &[], 5, 4000.0, 2.0);
        assert_eq!(none.episodes, 0);
        assert!(none.energy_j_per_l.is_nan() && none.unseen_stock_bound.is_nan());
    }
}
