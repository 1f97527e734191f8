//! Binding a described signal to a map: found by name, checked for its kind and direction;
//! and reading a bound input from the image.

use super::kind;
use super::{Class, Signal, SignalSpec};
use crate::image::{Image, Quality, Tag};
use crate::io_map::{Access, DataType, IoMap, Required, SignalId};

/// Why the process image could not be bound to a map.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BindError {
    /// A signal its class requires is not in the map.
    #[error("{file}: signal \"{name}\" (class {}) is required by {} but not in the map", .class.name(), .class.needed_by())]
    Missing {
        /// The map's file.
        file: String,
        /// The signal's name.
        name: &'static str,
        /// Its class.
        class: Class,
    },
    /// The map's meters are not a complete set (see [`crate::metering::Metering::of`]).
    #[error(
        "{file}: {what} metering incomplete: missing {}; {fix}",
        .missing.join(", ")
    )]
    Metering {
        /// The map's file.
        file: String,
        /// Which meters: "energy" or "instrument air".
        what: &'static str,
        /// The signals the set lacks.
        missing: Vec<&'static str>,
        /// The ways to complete it.
        fix: String,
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

/// One bound input: its id and how its raw value reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Input {
    pub(super) id: SignalId,
    pub(super) form: kind::Form,
}

/// `spec`'s signal in `map`, checked against its kind and direction; None when it is not
/// mapped and its class does not require it.
pub(super) fn find(
    map: &IoMap,
    spec: &SignalSpec,
    stepping: bool,
) -> Result<Option<SignalId>, BindError> {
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
    if !need.kind.admits(signal) || signal.access != need.access {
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
pub(super) fn need(map: &IoMap, spec: &SignalSpec) -> Result<SignalId, BindError> {
    find(map, spec, false)?.ok_or_else(|| BindError::Missing {
        file: map.file().to_owned(),
        name: spec.name,
        class: spec.class,
    })
}

pub(super) fn input(
    map: &IoMap,
    spec: &SignalSpec,
    stepping: bool,
) -> Result<Option<Input>, BindError> {
    Ok(find(map, spec, stepping)?.and_then(|id| {
        map.get(id).map(|s| Input {
            id,
            form: kind::Form {
                scale: s.scale,
                absolute: s.is_absolute_counter(),
            },
        })
    }))
}

/// Decode one input of kind `K`; `absent` is what an unbound input reads.
pub(super) fn read<K: kind::Decode>(
    image: &Image,
    input: Option<Input>,
    absent: Signal<K::Value>,
) -> Signal<K::Value> {
    let Some(Input { id, form }) = input else {
        return absent;
    };
    match image.tag(id) {
        Some(tag) => K::decode(tag, form),
        None => K::decode(
            &Tag {
                value: 0.0,
                raw: 0,
                quality: Quality::CommLost,
                time_ns: 0,
            },
            form,
        ),
    }
}
