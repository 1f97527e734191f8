//! The generator of the process image: expands the description in `super` into the signal
//! table, the input structs, `all_good`, `distrust`, the bound ids, the output handles,
//! binding and decoding. Names in the expansion resolve where the description is.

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
                $(+ derived {
                    $(
                        $(#[doc = $ddoc:literal])*
                        $dfield:ident: $dty:ty;
                    )*
                })?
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

        /// The input fields of [`ProcessInputs`] outside the counter groups: the first
        /// entries of [`SIGNALS`], in description order.
        const INPUT_FIELDS: usize = [$(stringify!($field)),*].len();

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
                $($(
                    $(#[doc = $ddoc])*
                    pub $dfield: $dty,
                )*)?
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

            /// The quality of each input field outside the counter groups, by its index in
            /// [`SIGNALS`].
            fn field_goods(&self) -> [bool; INPUT_FIELDS] {
                [$(self.$field.good),*]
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
            /// Bind every signal of the description to `map` for a clock that steps the
            /// device or not: every signal its class requires must be there, and every mapped
            /// one must have the kind and direction described.
            fn bind_signals(
                map: &IoMap,
                stepping: bool,
                metering: Metering,
            ) -> Result<Binding, BindError> {
                Ok(Binding {
                    metering,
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

            /// Read the input field of index `index` in [`SIGNALS`] as unmapped from now
            /// on (its `else` value, good, or not good); any other index does nothing.
            fn unbind_field(&mut self, index: usize) {
                let slots: [&mut Option<Input>; INPUT_FIELDS] = [$(&mut self.inputs.$field),*];
                if let Some(slot) = slots.into_iter().nth(index) {
                    *slot = None;
                }
            }

            /// Decode the process inputs from `image` (an image of the bound map). No
            /// allocation, no panic.
            pub fn decode(&self, image: &Image) -> ProcessInputs {
                let ids = &self.inputs;
                let inputs = ProcessInputs {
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
                            $($($dfield: Default::default(),)*)?
                        };
                        Signal { value, good }
                    },)*
                };
                self.complete(inputs)
            }
        }
    };
}
