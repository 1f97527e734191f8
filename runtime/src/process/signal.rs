//! The description's vocabulary: a decoded value with its quality ([`Signal`]), the counter
//! value, a signal's class, kind and spec, and the typed output handles.

use serde::{Deserialize, Serialize};

use crate::image::{Clamp, Image, OutputError};
use crate::io_map::{Access, Kind, Required, SignalId};

/// One process value with its quality reduced to what control logic needs: usable or not.
///
/// `good` is true only when the tag's quality is Good (not stale, bad or comm-lost); logic
/// and interlocks never act on a value whose `good` is false as if it were good.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Signal<T> {
    /// The value in engineering units (meaningless when `good` is false).
    pub value: T,
    /// Quality is Good.
    pub good: bool,
}

impl<T: Copy> Signal<T> {
    /// A good value.
    pub const fn good(value: T) -> Self {
        Signal { value, good: true }
    }

    /// A value that must not be used (stale, bad or comm-lost).
    pub const fn bad(value: T) -> Self {
        Signal { value, good: false }
    }

    /// The value if good.
    pub fn get(&self) -> Option<T> {
        self.good.then_some(self.value)
    }
}

/// One device counter as read in a scan: raw counts and the io_map scale (engineering unit
/// per count), or an absolute `f32` reading (`absolute`: `raw` holds the float's bits).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Counter {
    /// Raw counter value (for an absolute reading, the bits of the `f32`).
    pub raw: u32,
    /// Engineering units per count.
    pub scale: f64,
    /// An absolute `f32` reading (`counter = "absolute"` in the map), not wrapping counts.
    #[serde(default)]
    pub absolute: bool,
}

impl Counter {
    /// A wrapping integer counter's reading.
    pub const fn counts(raw: u32, scale: f64) -> Counter {
        Counter {
            raw,
            scale,
            absolute: false,
        }
    }

    /// An absolute `f32` reading.
    pub fn reading(value: f32, scale: f64) -> Counter {
        Counter {
            raw: value.to_bits(),
            scale,
            absolute: true,
        }
    }

    /// The increase since `earlier`, in engineering units.
    ///
    /// Wrapping counts: the counter wraps modulo 2^32 like a real meter; a difference of
    /// 2^31 counts or more is not an increase but a reset (the device restarted, e.g. after
    /// a comm loss), and the increase is then counted from zero. (2^31 counts are 214 MJ at
    /// 0.1 J or 2147 m³ at 1 mL: no increase between two readings of this plant comes near.)
    ///
    /// An absolute reading: the float subtraction of the two readings, never wrapped. A
    /// reading below the one before is a reset (the meter restarted from zero), counted from
    /// zero like the wrapping counter's; the plausibility check refuses that reading
    /// ([`super::CounterCheck`]), so its period is not good. A non-finite reading is never
    /// good ([`super::kind::Counter`]); should one reach here, the increase is 0.
    pub fn since(&self, earlier: &Counter) -> f64 {
        if self.absolute {
            let now = f64::from(f32::from_bits(self.raw));
            let d = now - f64::from(f32::from_bits(earlier.raw));
            let d = if d < 0.0 { now } else { d };
            return if d.is_finite() { d * self.scale } else { 0.0 };
        }
        let d = self.raw.wrapping_sub(earlier.raw);
        let d = if d >= 1 << 31 { self.raw } else { d };
        f64::from(d) * self.scale
    }

    /// For an absolute reading: the signed float difference since `earlier` (engineering
    /// units; negative when it fell). None for wrapping counts.
    pub fn absolute_change(&self, earlier: &Counter) -> Option<f64> {
        self.absolute.then(|| {
            (f64::from(f32::from_bits(self.raw)) - f64::from(f32::from_bits(earlier.raw)))
                * self.scale
        })
    }
}

/// What the control program does with a signal (see the module header).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Class {
    /// The control program cannot run without it.
    Required,
    /// Used when mapped.
    Optional,
    /// Only reported (evaluation); never gates the control program.
    Reported,
    /// Required by the clocks that step the device (lockstep, virtual).
    Lockstep,
}

impl Class {
    /// The class's name in tables.
    pub const fn name(self) -> &'static str {
        match self {
            Class::Required => "required",
            Class::Optional => "optional",
            Class::Reported => "reported",
            Class::Lockstep => "lockstep",
        }
    }

    /// Whether a map must have the signal, for a clock that steps the device or not.
    pub const fn is_required(self, stepping: bool) -> bool {
        match self {
            Class::Required => true,
            Class::Lockstep => stepping,
            Class::Optional | Class::Reported => false,
        }
    }

    /// Whether the signal's quality gates the control program (in
    /// [`super::ProcessInputs::all_good`] and in its group's flag).
    pub const fn gates_control(self) -> bool {
        matches!(self, Class::Required | Class::Optional)
    }

    /// Who needs the signal, for error messages.
    pub const fn needed_by(self) -> &'static str {
        match self {
            Class::Required => "the control program",
            Class::Lockstep => "the lockstep and virtual clocks",
            Class::Optional | Class::Reported => "nothing (it is optional)",
        }
    }
}

/// How a signal's tag becomes a value of the control program.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SignalKind {
    /// A bit (coil or discrete input).
    Bit,
    /// A number in engineering units (a non-finite one is not good).
    Number,
    /// A device counter: wrapping raw counts and the map's scale, or an absolute `f32`
    /// reading ([`Counter`]).
    Counter,
    /// Bit `n` (from 0) of a status word held in a register.
    StatusBit(u32),
}

impl SignalKind {
    /// What the io_map must declare for it.
    pub const fn io_kind(self) -> Kind {
        match self {
            SignalKind::Bit => Kind::Bit,
            SignalKind::Number | SignalKind::StatusBit(_) => Kind::Number,
            SignalKind::Counter => Kind::Counter,
        }
    }
}

/// Where a signal's doc says what the program does without it.
const UNMAPPED: &str = "Unmapped: ";

/// One signal of the process image, as described.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SignalSpec {
    /// Its io_map name.
    pub name: &'static str,
    /// Where the control program sees it: a field of [`super::ProcessInputs`] (`group.member` in a
    /// counter group) or of [`super::Outputs`].
    pub field: &'static str,
    /// Read (input) or written (output).
    pub access: Access,
    /// Its kind.
    pub kind: SignalKind,
    /// Its class.
    pub class: Class,
    pub(super) doc: &'static str,
}

impl SignalSpec {
    /// What the io_map must declare for it.
    pub const fn required(&self) -> Required<'static> {
        Required {
            name: self.name,
            kind: self.kind.io_kind(),
            access: self.access,
            class: self.class.name(),
        }
    }

    /// Its doc, as written in the description.
    pub fn doc(&self) -> &'static str {
        self.doc.trim()
    }

    /// What the program does without it: the doc's text after "Unmapped: " (every optional
    /// signal's doc ends with it), None when the doc has none.
    pub fn without(&self) -> Option<&'static str> {
        self.doc().split_once(UNMAPPED).map(|(_, w)| w.trim())
    }

    /// What it is and what it adds to the program when mapped: the doc before its
    /// "Unmapped: " text.
    pub fn adds(&self) -> &'static str {
        self.doc()
            .split_once(UNMAPPED)
            .map_or(self.doc(), |(a, _)| a.trim())
    }
}

/// A bit output, proven at binding to be a bit the program writes in the map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BitOutput(pub(super) SignalId);

impl BitOutput {
    /// Its id in the map.
    pub const fn id(self) -> SignalId {
        self.0
    }

    /// Command it in `image` (an image of the map it was bound in: then this cannot fail).
    pub fn set(self, image: &mut Image, on: bool) -> Result<(), OutputError> {
        image.set_bit(self.0, on)
    }
}

/// A numeric output, proven at binding to be a number the program writes in the map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NumberOutput(pub(super) SignalId);

impl NumberOutput {
    /// Its id in the map.
    pub const fn id(self) -> SignalId {
        self.0
    }

    /// Command it in `image` in engineering units (an image of the map it was bound in:
    /// then this cannot fail); the image counts clamped values.
    pub fn set(self, image: &mut Image, value: f64) -> Result<Clamp, OutputError> {
        image.set_value(self.0, value)
    }
}
