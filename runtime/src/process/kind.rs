//! The kinds of the description: each says how it is declared in the io_map and, for
//! inputs, how a tag is decoded.

use super::{Signal, SignalKind};
use crate::image::Tag;

/// A kind of signal.
pub trait Kind {
    /// Its kind in [`super::SIGNALS`].
    const KIND: SignalKind;
}

/// How a bound signal's raw value reads, from its io_map entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Form {
    /// The io_map scale (engineering unit per count).
    pub scale: f64,
    /// An absolute `f32` counter reading (`counter = "absolute"`).
    pub absolute: bool,
}

/// An input kind: how a tag becomes a value.
pub trait Decode: Kind {
    /// The decoded value.
    type Value: Copy + Default;
    /// Decode `tag` (of a signal whose io_map entry reads as `form`).
    fn decode(tag: &Tag, form: Form) -> Signal<Self::Value>;
}

/// A bit: `raw != 0`.
#[derive(Debug)]
pub struct Bit;
/// A number in engineering units; not good when non-finite.
#[derive(Debug)]
pub struct Number;
/// A counter: wrapping raw counts and scale, or an absolute `f32` reading; an absolute
/// reading that is not a finite number is not good.
#[derive(Debug)]
pub struct Counter;
/// Bit `N` of a status word (read as a number).
#[derive(Debug)]
pub struct StatusBit<const N: u32>;
/// A number the control program can do without (an optional level): `Some(value)` in
/// engineering units when mapped (not good when non-finite); an unmapped one reads `None`,
/// "unavailable", so that nothing acts on a made-up value.
#[derive(Debug)]
pub struct MaybeNumber;
/// A wrapping counter that may be left unmapped (a meter the plant may not have): decoded
/// as `Some(counter)`; an unmapped one reads `None`.
#[derive(Debug)]
pub struct Meter;
/// An actuator's running feedback: a bit in the map, decoded as `Some(running)`; an
/// unmapped one reads `None`, "no feedback" (the actuator is then not monitored).
#[derive(Debug)]
pub struct Feedback;

impl Kind for Bit {
    const KIND: SignalKind = SignalKind::Bit;
}
impl Kind for Number {
    const KIND: SignalKind = SignalKind::Number;
}
impl Kind for MaybeNumber {
    const KIND: SignalKind = SignalKind::Number;
}
impl Kind for Counter {
    const KIND: SignalKind = SignalKind::Counter;
}
impl Kind for Meter {
    const KIND: SignalKind = SignalKind::Counter;
}
impl Kind for Feedback {
    const KIND: SignalKind = SignalKind::Bit;
}
impl<const N: u32> Kind for StatusBit<N> {
    const KIND: SignalKind = SignalKind::StatusBit(N);
}

impl Decode for Bit {
    type Value = bool;
    fn decode(tag: &Tag, _form: Form) -> Signal<bool> {
        Signal {
            value: tag.raw != 0,
            good: tag.quality.is_good(),
        }
    }
}

impl Decode for Number {
    type Value = f64;
    fn decode(tag: &Tag, _form: Form) -> Signal<f64> {
        Signal {
            value: tag.value,
            good: tag.quality.is_good() && tag.value.is_finite(),
        }
    }
}

impl Decode for MaybeNumber {
    type Value = Option<f64>;
    fn decode(tag: &Tag, form: Form) -> Signal<Option<f64>> {
        let n = Number::decode(tag, form);
        Signal {
            value: Some(n.value),
            good: n.good,
        }
    }
}

impl Decode for Counter {
    type Value = super::Counter;
    fn decode(tag: &Tag, form: Form) -> Signal<super::Counter> {
        Signal {
            value: super::Counter {
                raw: tag.raw,
                scale: form.scale,
                absolute: form.absolute,
            },
            // An absolute reading's tag value is the float (times scale): NaN or infinite
            // says the meter gave no number.
            good: tag.quality.is_good() && (!form.absolute || tag.value.is_finite()),
        }
    }
}

impl Decode for Meter {
    type Value = Option<super::Counter>;
    fn decode(tag: &Tag, form: Form) -> Signal<Option<super::Counter>> {
        let Signal { value, good } = Counter::decode(tag, form);
        Signal {
            value: Some(value),
            good,
        }
    }
}

impl<const N: u32> Decode for StatusBit<N> {
    type Value = bool;
    fn decode(tag: &Tag, _form: Form) -> Signal<bool> {
        // A bit beyond the 32 of the raw value is never set.
        let mask = 1u32.checked_shl(N).unwrap_or(0);
        Signal {
            value: tag.raw & mask != 0,
            good: tag.quality.is_good(),
        }
    }
}

impl Decode for Feedback {
    type Value = Option<bool>;
    fn decode(tag: &Tag, _form: Form) -> Signal<Option<bool>> {
        Signal {
            value: Some(tag.raw != 0),
            good: tag.quality.is_good(),
        }
    }
}
