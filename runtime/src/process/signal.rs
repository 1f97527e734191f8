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

/// One wrapping device counter: raw counts and the io_map scale (engineering unit per count).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Counter {
    /// Raw counter value.
    pub raw: u32,
    /// Engineering units per count.
    pub scale: f64,
}

impl Counter {
    /// The increase since `earlier`, in engineering units. The counter wraps modulo 2^32
    /// like a real meter; a difference of 2^31 counts or more is not an increase but a reset
    /// (the device restarted, e.g. after a comm loss), and the increase is then counted from
    /// zero. (2^31 counts are 214 MJ at 0.1 J or 2147 m³ at 1 mL: no increase between two
    /// readings of this plant comes near.)
    pub fn since(&self, earlier: &Counter) -> f64 {
        let d = self.raw.wrapping_sub(earlier.raw);
        let d = if d >= 1 << 31 { self.raw } else { d };
        f64::from(d) * self.scale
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
    /// A wrapping device counter: raw counts and the map's scale ([`Counter`]).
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
