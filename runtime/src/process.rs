//! The process image of the control program: every signal it reads or writes, described once
//! (the `process_image!` invocation below), and everything that follows from the description.
//!
//! Each signal states its field (where the control program sees it), its io_map name, its
//! kind ([`kind`]: bit, number, wrapping counter, a bit of a status word), its class
//! ([`Class`]) and its doc. Generated from that one list:
//!
//! - [`SIGNALS`]: the table of every signal ([`SignalSpec`]), for tools and tests;
//! - [`required_signals`]: what [`IoMap::load`] must find for a clock;
//! - [`ProcessInputs`] (with the counter group [`MeterCounters`]): the typed inputs of one
//!   scan; [`ProcessInputs::all_good`] and [`ProcessInputs::distrust`];
//! - [`Binding`]: the signals resolved once in a map (each checked for its kind and
//!   direction), decoding of the image into [`ProcessInputs`] ([`Binding::decode`]) and the
//!   typed output handles ([`Outputs`]).
//!
//! Adding a signal is one line in the description (with its doc); a field of the control
//! program then exists, is decoded, distrusted on comm loss and counted in `all_good`.
//!
//! Classes:
//! - **required**: the control program cannot run without it; a map without it is refused.
//! - **optional**: used when mapped. Unmapped, it reads as the value after `else` (which an
//!   optional signal must have: the description does not compile without it), good: what
//!   the program assumes without the signal. A signal with no such value takes a kind whose
//!   value can say "unavailable".
//! - **reported**: only reported (evaluation), never a reason to distrust a scan: its quality
//!   is left out of [`ProcessInputs::all_good`] and of its group's flag. Unmapped, it reads as
//!   the value after `else`, or as not good.
//! - **lockstep**: required by the clocks that step the device (lockstep, virtual); a realtime
//!   scan never writes it.
//!
//! Quality: an input's `good` is true only when its tag is Good (and, for a number, finite);
//! a counter group is good when every member that the control program uses is. On comm loss
//! the scan distrusts every input, whatever it read ([`ProcessInputs::distrust`]).
//!
//! Guarantees: decoding and output encoding allocate nothing and never panic; binding (once,
//! at construction) allocates only its error messages.

use serde::{Deserialize, Serialize};

use crate::image::{Clamp, Image, OutputError, Quality, Tag};
use crate::io_map::{Access, DataType, IoMap, Kind, Required, SignalId};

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
    /// [`ProcessInputs::all_good`] and in its group's flag).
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
            SignalKind::Number | SignalKind::Counter | SignalKind::StatusBit(_) => Kind::Number,
        }
    }
}

/// One signal of the process image, as described.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SignalSpec {
    /// Its io_map name.
    pub name: &'static str,
    /// Where the control program sees it: a field of [`ProcessInputs`] (`group.member` in a
    /// counter group) or of [`Outputs`].
    pub field: &'static str,
    /// Read (input) or written (output).
    pub access: Access,
    /// Its kind.
    pub kind: SignalKind,
    /// Its class.
    pub class: Class,
    doc: &'static str,
}

impl SignalSpec {
    /// What the io_map must declare for it.
    pub const fn required(&self) -> Required<'static> {
        Required {
            name: self.name,
            kind: self.kind.io_kind(),
            access: self.access,
        }
    }

    /// Its doc, as written in the description.
    pub fn doc(&self) -> &'static str {
        self.doc.trim()
    }
}

/// The kinds of the description: each says how it is declared in the io_map and, for
/// inputs, how a tag is decoded.
pub mod kind {
    use super::{Signal, SignalKind, Tag};

    /// A kind of signal.
    pub trait Kind {
        /// Its kind in [`super::SIGNALS`].
        const KIND: SignalKind;
    }

    /// An input kind: how a tag becomes a value.
    pub trait Decode: Kind {
        /// The decoded value.
        type Value: Copy + Default;
        /// Decode `tag` (of a signal whose io_map scale is `scale`).
        fn decode(tag: &Tag, scale: f64) -> Signal<Self::Value>;
    }

    /// A bit: `raw != 0`.
    #[derive(Debug)]
    pub struct Bit;
    /// A number in engineering units; not good when non-finite.
    #[derive(Debug)]
    pub struct Number;
    /// A wrapping counter: raw counts and scale.
    #[derive(Debug)]
    pub struct Counter;
    /// Bit `N` of a status word (read as a number).
    #[derive(Debug)]
    pub struct StatusBit<const N: u32>;

    impl Kind for Bit {
        const KIND: SignalKind = SignalKind::Bit;
    }
    impl Kind for Number {
        const KIND: SignalKind = SignalKind::Number;
    }
    impl Kind for Counter {
        const KIND: SignalKind = SignalKind::Counter;
    }
    impl<const N: u32> Kind for StatusBit<N> {
        const KIND: SignalKind = SignalKind::StatusBit(N);
    }

    impl Decode for Bit {
        type Value = bool;
        fn decode(tag: &Tag, _scale: f64) -> Signal<bool> {
            Signal {
                value: tag.raw != 0,
                good: tag.quality.is_good(),
            }
        }
    }

    impl Decode for Number {
        type Value = f64;
        fn decode(tag: &Tag, _scale: f64) -> Signal<f64> {
            Signal {
                value: tag.value,
                good: tag.quality.is_good() && tag.value.is_finite(),
            }
        }
    }

    impl Decode for Counter {
        type Value = super::Counter;
        fn decode(tag: &Tag, scale: f64) -> Signal<super::Counter> {
            Signal {
                value: super::Counter {
                    raw: tag.raw,
                    scale,
                },
                good: tag.quality.is_good(),
            }
        }
    }

    impl<const N: u32> Decode for StatusBit<N> {
        type Value = bool;
        fn decode(tag: &Tag, _scale: f64) -> Signal<bool> {
            // A bit beyond the 32 of the raw value is never set.
            let mask = 1u32.checked_shl(N).unwrap_or(0);
            Signal {
                value: tag.raw & mask != 0,
                good: tag.quality.is_good(),
            }
        }
    }
}

/// A bit output, proven at binding to be a bit the program writes in the map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BitOutput(SignalId);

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
pub struct NumberOutput(SignalId);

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

/// Why the process image could not be bound to a map.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BindError {
    /// A signal its class requires is not in the map.
    #[error("{file}: signal \"{name}\" is required by {} but not in the map", .class.needed_by())]
    Missing {
        /// The map's file.
        file: String,
        /// The signal's name.
        name: &'static str,
        /// Its class.
        class: Class,
    },
    /// A signal is in the map with another kind or direction than the description's.
    #[error(
        "{file}: signal \"{name}\": the control program needs {need}, found type {data_type} with access \"{}\"",
        .access.name()
    )]
    Mismatch {
        /// The map's file.
        file: String,
        /// The signal's name.
        name: &'static str,
        /// What the description declares.
        need: Required<'static>,
        /// The map's type.
        data_type: DataType,
        /// The map's access.
        access: Access,
    },
}

/// One bound input: its id and io_map scale.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Input {
    id: SignalId,
    scale: f64,
}

/// `spec`'s signal in `map`, checked against its kind and direction; None when it is not
/// mapped and its class does not require it.
fn find(map: &IoMap, spec: &SignalSpec, stepping: bool) -> Result<Option<SignalId>, BindError> {
    let found = map
        .signal(spec.name)
        .and_then(|id| Some((id, map.get(id)?)));
    let Some((id, signal)) = found else {
        return if spec.class.is_required(stepping) {
            Err(BindError::Missing {
                file: map.file().to_owned(),
                name: spec.name,
                class: spec.class,
            })
        } else {
            Ok(None)
        };
    };
    let need = spec.required();
    let is_bit = signal.data_type == DataType::Bool;
    if is_bit != (need.kind == Kind::Bit) || signal.access != need.access {
        return Err(BindError::Mismatch {
            file: map.file().to_owned(),
            name: spec.name,
            need,
            data_type: signal.data_type,
            access: signal.access,
        });
    }
    Ok(Some(id))
}

/// As [`find`], for a signal the binding must hold.
fn need(map: &IoMap, spec: &SignalSpec) -> Result<SignalId, BindError> {
    find(map, spec, false)?.ok_or_else(|| BindError::Missing {
        file: map.file().to_owned(),
        name: spec.name,
        class: spec.class,
    })
}

fn input(map: &IoMap, spec: &SignalSpec, stepping: bool) -> Result<Option<Input>, BindError> {
    Ok(find(map, spec, stepping)?.and_then(|id| map.get(id).map(|s| Input { id, scale: s.scale })))
}

/// Decode one input of kind `K`; `absent` is what an unbound input reads.
fn read<K: kind::Decode>(
    image: &Image,
    input: Option<Input>,
    absent: Signal<K::Value>,
) -> Signal<K::Value> {
    let Some(Input { id, scale }) = input else {
        return absent;
    };
    match image.tag(id) {
        Some(tag) => K::decode(tag, scale),
        None => K::decode(
            &Tag {
                value: 0.0,
                raw: 0,
                quality: Quality::CommLost,
                time_ns: 0,
            },
            scale,
        ),
    }
}

/// The parts of the description's expansion: a signal's spec, and what depends on its class
/// or kind.
macro_rules! image_parts {
    // A signal's io_map name: as written, or its field's name.
    (@name $field:ident) => { stringify!($field) };
    (@name $field:ident $name:literal) => { $name };
    (@spec $name:expr, $field:expr, $access:ident, $kind:ty, $class:ident, $doc:expr) => {
        SignalSpec {
            name: $name,
            field: $field,
            access: Access::$access,
            kind: <$kind as kind::Kind>::KIND,
            class: Class::$class,
            doc: $doc,
        }
    };
    // An optional signal must say what it reads when unmapped.
    (@check $field:ident Optional) => {
        compile_error!(concat!(
            "optional signal `", stringify!($field),
            "` needs `else <value>`: what it reads when unmapped"
        ));
    };
    (@check $field:ident $class:ident $($absent:expr)?) => {};
    // What an unbound input reads: the `else` value, good, or not good.
    (@absent) => { Signal::bad(Default::default()) };
    (@absent $value:expr) => { Signal::good($value) };
    // An output's handle: held unconditionally when required.
    (@handle Bit) => { BitOutput };
    (@handle Number) => { NumberOutput };
    (@slot Required, $kind:ident) => { image_parts!(@handle $kind) };
    (@slot $class:ident, $kind:ident) => { Option<image_parts!(@handle $kind)> };
    (@bind Required, $kind:ident, $map:expr, $spec:expr, $stepping:expr) => {
        image_parts!(@handle $kind)(need($map, $spec)?)
    };
    (@bind $class:ident, $kind:ident, $map:expr, $spec:expr, $stepping:expr) => {
        find($map, $spec, $stepping)?.map(image_parts!(@handle $kind))
    };
}

/// Generates the process image from its description (see the module header).
macro_rules! process_image {
    (
        inputs {
            $(
                $(#[doc = $doc:literal])*
                $field:ident: $kind:ident $(<$kn:literal>)? $(= $name:literal)?,
                $class:ident $(else $absent:expr)?;
            )*
        }
        groups {
            $(
                $(#[doc = $gdoc:literal])*
                $group:ident: $Group:ident {
                    $(
                        $(#[doc = $mdoc:literal])*
                        $member:ident: $mkind:ident $(<$mkn:literal>)? $(= $mname:literal)?,
                        $mclass:ident $(else $mabsent:expr)?;
                    )*
                }
            )*
        }
        outputs {
            $(
                $(#[doc = $odoc:literal])*
                $out:ident: $okind:ident $(= $oname:literal)?, $oclass:ident;
            )*
        }
    ) => {
        $(image_parts!(@check $field $class $($absent)?);)*
        $($(image_parts!(@check $member $mclass $($mabsent)?);)*)*

        /// Every signal of the process image, in description order: inputs, counter groups,
        /// outputs.
        pub const SIGNALS: &[SignalSpec] = &[
            $(image_parts!(@spec image_parts!(@name $field $($name)?), stringify!($field), Read,
                kind::$kind $(<$kn>)?, $class, concat!($($doc),*)),)*
            $($(image_parts!(@spec image_parts!(@name $member $($mname)?), concat!(stringify!($group), ".", stringify!($member)),
                Read, kind::$mkind $(<$mkn>)?, $mclass, concat!($($mdoc),*)),)*)*
            $(image_parts!(@spec image_parts!(@name $out $($oname)?), stringify!($out), Write,
                kind::$okind, $oclass, concat!($($odoc),*)),)*
        ];

        $(
            $(#[doc = $gdoc])*
            #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
            pub struct $Group {
                $(
                    $(#[doc = $mdoc])*
                    pub $member: <kind::$mkind $(<$mkn>)? as kind::Decode>::Value,
                )*
            }
        )*

        /// The typed process inputs of one scan, decoded from the input image.
        ///
        /// Names are the plant's (io_map signal names, units added where the name has none).
        #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
        pub struct ProcessInputs {
            $(
                $(#[doc = $doc])*
                pub $field: Signal<<kind::$kind $(<$kn>)? as kind::Decode>::Value>,
            )*
            $(
                $(#[doc = $gdoc])*
                pub $group: Signal<$Group>,
            )*
        }

        impl ProcessInputs {
            /// Every input good, with its kind's default value (false, 0, zero counters):
            /// the base of inputs written by hand, e.g. in a controller's tests
            /// (`ProcessInputs { buffer_2_full: Signal::good(true), ..ProcessInputs::good_default() }`).
            pub fn good_default() -> ProcessInputs {
                ProcessInputs {
                    $($field: Signal::good(Default::default()),)*
                    $($group: Signal::good(Default::default()),)*
                }
            }

            /// Every input the control program uses is good (reported signals aside).
            pub fn all_good(&self) -> bool {
                true
                    $(&& (self.$field.good || !Class::$class.gates_control()))*
                    $(&& self.$group.good)*
            }

            /// Mark every input not good. A comm-lost scan trusts nothing it read, not even
            /// a request answered before the link failed: the interlocks then force every
            /// actuator off and the decision period is not good.
            pub fn distrust(&mut self) {
                $(self.$field.good = false;)*
                $(self.$group.good = false;)*
            }
        }

        /// The bound inputs, one per input signal and group member.
        #[derive(Debug, Clone, Copy, PartialEq)]
        struct InputIds {
            $($field: Option<Input>,)*
            $($($member: Option<Input>,)*)*
        }

        /// The typed output handles of a map (an optional or lockstep output only when mapped).
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub struct Outputs {
            $(
                $(#[doc = $odoc])*
                pub $out: image_parts!(@slot $oclass, $okind),
            )*
        }

        impl Binding {
            /// Bind the description to `map` for a clock that steps the device or not: every
            /// signal its class requires must be there, and every mapped one must have the
            /// kind and direction described.
            pub fn bind(map: &IoMap, stepping: bool) -> Result<Binding, BindError> {
                Ok(Binding {
                    inputs: InputIds {
                        $($field: input(map, &image_parts!(@spec image_parts!(@name $field $($name)?), "", Read,
                            kind::$kind $(<$kn>)?, $class, ""), stepping)?,)*
                        $($($member: input(map, &image_parts!(@spec image_parts!(@name $member $($mname)?), "", Read,
                            kind::$mkind $(<$mkn>)?, $mclass, ""), stepping)?,)*)*
                    },
                    outputs: Outputs {
                        $($out: image_parts!(@bind $oclass, $okind, map,
                            &image_parts!(@spec image_parts!(@name $out $($oname)?), "", Write, kind::$okind, $oclass, ""),
                            stepping),)*
                    },
                })
            }

            /// Decode the process inputs from `image` (an image of the bound map). No
            /// allocation, no panic.
            pub fn decode(&self, image: &Image) -> ProcessInputs {
                let ids = &self.inputs;
                ProcessInputs {
                    $($field: read::<kind::$kind $(<$kn>)?>(
                        image,
                        ids.$field,
                        image_parts!(@absent $($absent)?),
                    ),)*
                    $($group: {
                        let mut good = true;
                        let value = $Group {
                            $($member: {
                                let s = read::<kind::$mkind $(<$mkn>)?>(
                                    image,
                                    ids.$member,
                                    image_parts!(@absent $($mabsent)?),
                                );
                                good &= s.good || !Class::$mclass.gates_control();
                                s.value
                            },)*
                        };
                        Signal { value, good }
                    },)*
                }
            }
        }
    };
}

/// The process image resolved in one map: the inputs' ids (with their scales) and the typed
/// output handles. Built once ([`Binding::bind`]); decoding through it allocates nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Binding {
    inputs: InputIds,
    outputs: Outputs,
}

impl Binding {
    /// The typed output handles.
    pub fn outputs(&self) -> &Outputs {
        &self.outputs
    }
}

// The description. Each signal: `field: kind [= "io_map name"], class [else value];` — the
// io_map name when it is not the field's, the value an unmapped signal reads (good) after
// `else`; the doc comment above it is the field's doc and the signal's doc in `SIGNALS`.
process_image! {
    inputs {
        /// Buffer 1 (container) below its empty switch.
        buffer_1_empty: Bit, Required;
        /// Buffer 1 at or above its full switch.
        buffer_1_full: Bit, Required;
        /// Buffer 2 below its empty switch.
        buffer_2_empty: Bit, Required;
        /// Buffer 2 at or above its full switch.
        buffer_2_full: Bit, Required;
        /// Dosing buffer 3 below its empty switch.
        buffer_3_empty: Bit, Required;
        /// Dosing buffer 3 at or above its full switch.
        buffer_3_full: Bit, Required;
        /// Mini hopper 1 overflow switch.
        mini_hopper_1_overflow: Bit, Required;
        /// Mini hopper 2 overflow switch.
        mini_hopper_2_overflow: Bit, Required;
        /// Mini hopper 1 level (%).
        mini_hopper_1_level_pct: Number = "mini_hopper_1_level", Required;
        /// Mini hopper 2 level (%).
        mini_hopper_2_level_pct: Number = "mini_hopper_2_level", Required;
        /// Buffer 1 level (%).
        buffer_1_level_pct: Number = "buffer_1_level", Required;
        /// Buffer 2 level (%).
        buffer_2_level_pct: Number = "buffer_2_level", Required;
        /// Dosing buffer 3 weight (kg).
        buffer_3_weight_kg: Number = "buffer_3_weight", Required;
        /// The device's heartbeat watchdog has tripped (its actuators are forced off).
        /// Unmapped: never tripped.
        watchdog_tripped: Bit, Optional else false;
    }
    groups {
        /// The device's energy (J) and volume (L) counters (raw, wrapping), as read in one
        /// scan; good when every counter the control program uses is.
        meters: MeterCounters {
            /// Belt conveyor electrical energy.
            energy_belt_conveyor: Counter, Required;
            /// Vibration conveyor electrical energy.
            energy_vibration_conveyor: Counter, Required;
            /// Vacuum pump 1 electrical energy.
            energy_vacuum_pump_1: Counter, Required;
            /// Vacuum pump 2 electrical energy.
            energy_vacuum_pump_2: Counter, Required;
            /// Rotary feeder electrical energy.
            energy_rotary_feeder: Counter, Required;
            /// Vibration conveyor instrument air (electrical equivalent).
            air_energy_vibration_conveyor: Counter, Required;
            /// Vacuum pump 1 instrument air (electrical equivalent).
            air_energy_vacuum_pump_1: Counter, Required;
            /// Vacuum pump 2 instrument air (electrical equivalent).
            air_energy_vacuum_pump_2: Counter, Required;
            /// Total counted energy (electrical, plus air when the device counts it).
            energy_total: Counter, Required;
            /// Volume delivered by the rotary feeder.
            volume_delivered: Counter, Required;
            /// Volume spilled, all elements.
            volume_spilled: Counter, Required;
            /// Demand shortfall.
            volume_shortfall: Counter, Required;
            /// Volume supplied into buffer 1.
            volume_supplied: Counter, Required;
            /// The device counts instrument air in its total (status word, bit 2).
            /// Unmapped: air is taken as not counted.
            air_counted: StatusBit<2> = "status", Optional else false;
        }
    }
    outputs {
        /// Vacuum pump 1 on.
        vacuum_pump_1_on: Bit, Required;
        /// Vibration conveyor on.
        vibration_conveyor_on: Bit, Required;
        /// Vacuum pump 2 on.
        vacuum_pump_2_on: Bit, Required;
        /// Belt conveyor speed setpoint (rpm); 0 = off.
        belt_conveyor_speed_setpoint: Number, Required;
        /// The scan counter the device's watchdog watches: written every scan.
        heartbeat: Number, Required;
        /// Integration steps the device makes before it answers (lockstep and virtual
        /// clocks): written on demand before each scan's read, never with the cyclic outputs
        /// (a realtime device refuses a write that includes it).
        step: Number, Lockstep;
    }
}

/// How many signals a map must have, for a clock that steps the device or not.
const fn required_count(stepping: bool) -> usize {
    let mut n = 0;
    let mut i = 0;
    while i < SIGNALS.len() {
        n += SIGNALS[i].class.is_required(stepping) as usize;
        i += 1;
    }
    n
}

/// The signals a map must have, in description order (`N` from [`required_count`]).
const fn required_list<const N: usize>(stepping: bool) -> [Required<'static>; N] {
    let mut out = [Required {
        name: "",
        kind: Kind::Bit,
        access: Access::Read,
    }; N];
    let (mut i, mut k) = (0, 0);
    while i < SIGNALS.len() {
        if SIGNALS[i].class.is_required(stepping) {
            out[k] = SIGNALS[i].required();
            k += 1;
        }
        i += 1;
    }
    out
}

const REQUIRED_REALTIME: [Required<'static>; required_count(false)] = required_list(false);
const REQUIRED_STEPPING: [Required<'static>; required_count(true)] = required_list(true);

/// The signals a map must have for the control program (pass to [`IoMap::load`]): the
/// required ones, and the lockstep ones when the clock steps the device (lockstep, virtual;
/// see [`crate::scan::Clock::steps`]).
pub const fn required_signals(stepping: bool) -> &'static [Required<'static>] {
    if stepping {
        &REQUIRED_STEPPING
    } else {
        &REQUIRED_REALTIME
    }
}
