//! The address space, built once from the map before the first scan:
//!
//! ```text
//! Objects/ecoscan/
//!   Devices/<device>/            link_up, reconnects, failed_requests
//!     <table>/<signal>           one folder per Modbus table the device has in the map
//!   Controller/                  name, the current action's fields, episode, energies,
//!     interlocks/<interlock>/    active, trips
//!   ScanStatistics/              scans, overruns, missed and comm-lost cycles, exec, lateness
//! ```
//!
//! Every node is in the ecoscan namespace with a string NodeId of its path below
//! `ecoscan/` (e.g. `Devices/device/input_register/buffer_1_level`) and a browse name in that
//! namespace. A signal is a Double of its engineering value (a Boolean for a bit) with the
//! map's description, its unit as the EngineeringUnits property and its min..max as the
//! EURange property where the map gives them (an AnalogItemType then, BaseAnalogType
//! without a range). Every variable is readable only (AccessLevel CurrentRead) and starts
//! BadWaitingForInitialData.
//!
//! Nothing here panics: every node built has a NodeId, a browse name and a data type (what
//! the stack's builders assert), and `ns` must be a namespace of the address space (what
//! `add_folder` asserts): the server passes its node manager's own.

use opcua::server::address_space::{AddressSpace, NodeType, VariableBuilder};
use opcua::types::{
    DataTypeId, DataValue, EUInformation, ExtensionObject, NodeId, QualifiedName, Range,
    StatusCode, VariableTypeId, Variant,
};
use runtime::io_map::{DataType, IoMap, Signal};
use runtime::modbus::Table;

use super::values::{self, CONTROLLER, DEVICE, Field, INTERLOCK, Kind, SCAN};

/// Where a published variable's value comes from in a snapshot.
#[derive(Debug, Clone, Copy)]
pub enum Source {
    /// The tag of the signal at this index of the map.
    Signal {
        /// Index into the map's signals (and the snapshot's tags).
        index: usize,
        /// The variable is a Boolean.
        bit: bool,
    },
    /// A computed field; `index` is the device's or interlock's.
    Field {
        /// The field.
        field: &'static Field,
        /// Passed to [`Field::read`].
        index: usize,
    },
}

/// A variable the updater keeps current.
#[derive(Debug, Clone)]
pub struct Published {
    /// Its node.
    pub id: NodeId,
    /// Its value.
    pub source: Source,
}

/// The UNECE code list the EngineeringUnits' namespace names (OPC UA Part 8, 5.6.3).
const UNECE_UNITS: &str = "http://www.opcfoundation.org/UA/units/un/cefact";

/// The address space under construction.
struct Builder<'a> {
    space: &'a mut AddressSpace,
    ns: u16,
    sampling_ms: f64,
    published: Vec<Published>,
}

impl Builder<'_> {
    fn id(&self, path: &str) -> NodeId {
        NodeId::new(self.ns, path)
    }

    fn folder(&mut self, path: &str, name: &str, parent: &NodeId) -> NodeId {
        let id = self.id(path);
        self.space
            .add_folder(&id, QualifiedName::new(self.ns, name), name, parent);
        id
    }

    /// A variable with the standard properties of its unit and range.
    #[allow(clippy::too_many_arguments)]
    fn variable(
        &mut self,
        path: &str,
        name: &str,
        description: &str,
        kind: Kind,
        unit: &str,
        range: Option<(f64, f64)>,
        parent: &NodeId,
    ) -> NodeId {
        let id = self.id(path);
        let type_definition = match (kind, range) {
            (Kind::Boolean, _) => VariableTypeId::BaseDataVariableType,
            (_, Some(_)) => VariableTypeId::AnalogItemType,
            (_, None) => VariableTypeId::BaseAnalogType,
        };
        VariableBuilder::new(&id, QualifiedName::new(self.ns, name), name)
            .data_type(kind.data_type())
            .value(Variant::from(kind.placeholder()))
            .description(description)
            .minimum_sampling_interval(self.sampling_ms)
            .has_type_definition(type_definition)
            .organized_by(parent.clone())
            .insert(self.space);
        if !unit.is_empty() {
            let units = EUInformation {
                namespace_uri: UNECE_UNITS.into(),
                // -1: no UNECE code given (Part 8, 5.6.3); the display name is the map's unit.
                unit_id: -1,
                display_name: unit.into(),
                description: unit.into(),
            };
            self.property(
                &id,
                path,
                "EngineeringUnits",
                DataTypeId::EUInformation,
                ExtensionObject::from_message(units),
            );
        }
        if let Some((low, high)) = range {
            self.property(
                &id,
                path,
                "EURange",
                DataTypeId::Range,
                ExtensionObject::from_message(Range { low, high }),
            );
        }
        if let Some(NodeType::Variable(variable)) = self.space.find_mut(&id) {
            variable.set_data_value(DataValue {
                value: Some(Variant::from(kind.placeholder())),
                status: Some(StatusCode::BadWaitingForInitialData),
                ..DataValue::default()
            });
        }
        id
    }

    /// A standard property (browse name in namespace 0, as Part 8 declares it).
    fn property(
        &mut self,
        of: &NodeId,
        path: &str,
        name: &str,
        data_type: DataTypeId,
        value: ExtensionObject,
    ) {
        VariableBuilder::new(&self.id(&format!("{path}/{name}")), name, name)
            .data_type(data_type)
            .value(value)
            .has_type_definition(VariableTypeId::PropertyType)
            .property_of(of.clone())
            .insert(self.space);
    }

    fn signal(&mut self, index: usize, signal: &Signal, path: &str, parent: &NodeId) {
        let bit = signal.data_type == DataType::Bool;
        let kind = if bit { Kind::Boolean } else { Kind::Double };
        let range = signal.min.zip(signal.max).filter(|_| !bit);
        let unit = if bit { "" } else { signal.unit.as_str() };
        let id = self.variable(
            path,
            &signal.name,
            &signal.description,
            kind,
            unit,
            range,
            parent,
        );
        self.published.push(Published {
            id,
            source: Source::Signal { index, bit },
        });
    }

    fn fields(&mut self, fields: &'static [Field], index: usize, path: &str, parent: &NodeId) {
        for field in fields {
            let id = self.variable(
                &format!("{path}/{}", field.name),
                field.name,
                field.description,
                field.kind,
                field.unit,
                None,
                parent,
            );
            self.published.push(Published {
                id,
                source: Source::Field { field, index },
            });
        }
    }
}

/// Build the address space of `map` in namespace `ns` (every variable's minimum sampling
/// interval `sampling_ms`, the scan's period) and return the variables to keep current, in
/// the order the updater reads them. `controller` is the controller's name.
pub fn build(
    space: &mut AddressSpace,
    ns: u16,
    map: &IoMap,
    controller: &str,
    sampling_ms: f64,
) -> Vec<Published> {
    let mut b = Builder {
        space,
        ns,
        sampling_ms,
        published: Vec::new(),
    };
    let root = b.folder("ecoscan", "ecoscan", &NodeId::objects_folder_id());
    let devices = b.folder("Devices", "Devices", &root);
    for (d, device) in map.devices().iter().enumerate() {
        let path = format!("Devices/{}", device.name);
        let folder = b.folder(&path, &device.name, &devices);
        b.fields(&DEVICE, d, &path, &folder);
        for table in Table::ALL {
            let on_table = |s: &&Signal| s.device.index() == d && s.table == table;
            if !map.signals().iter().any(|s| on_table(&s)) {
                continue;
            }
            let table_path = format!("{path}/{}", table.name());
            let table_folder = b.folder(&table_path, table.name(), &folder);
            for (index, signal) in map.signals().iter().enumerate() {
                if on_table(&signal) {
                    let signal_path = format!("{table_path}/{}", signal.name);
                    b.signal(index, signal, &signal_path, &table_folder);
                }
            }
        }
    }
    let ctl = b.folder("Controller", "Controller", &root);
    let name = b.id("Controller/name");
    VariableBuilder::new(&name, QualifiedName::new(ns, "name"), "name")
        .data_type(DataTypeId::String)
        .value(controller)
        .description("The controller deciding the actions")
        .has_type_definition(VariableTypeId::BaseDataVariableType)
        .organized_by(ctl.clone())
        .insert(b.space);
    b.fields(&CONTROLLER, 0, "Controller", &ctl);
    let interlocks = b.folder("Controller/interlocks", "interlocks", &ctl);
    for (i, interlock) in values::interlock_names().enumerate() {
        let path = format!("Controller/interlocks/{interlock}");
        let folder = b.folder(&path, interlock, &interlocks);
        b.fields(&INTERLOCK, i, &path, &folder);
    }
    let scan = b.folder("ScanStatistics", "ScanStatistics", &root);
    b.fields(&SCAN, 0, "ScanStatistics", &scan);
    b.published
}

#[cfg(test)]
mod tests {
    use super::*;
    use opcua::server::address_space::NodeBase as _;

    const MAP: &str = r#"
[device]
name = "plc"
host = "127.0.0.1"
port = 5020
unit_id = 1
timeout_ms = 5

[[signal]]
name = "pump_on"
table = "coil"
address = 0
type = "bool"
description = "the pump"

[[signal]]
name = "level"
table = "input_register"
address = 0
type = "u16"
scale = 0.1
unit = "%"
min = 0.0
max = 100.0

[[signal]]
name = "speed"
table = "holding_register"
address = 0
type = "u16"
unit = "rpm"
"#;

    fn built() -> (AddressSpace, Vec<Published>, IoMap) {
        let map = IoMap::parse("test.toml", MAP, &[]).expect("the test map");
        let mut space = AddressSpace::new();
        space.add_namespace("urn:test", 2);
        let published = build(&mut space, 2, &map, "rule", 10.0);
        (space, published, map)
    }

    fn node<'a>(space: &'a AddressSpace, path: &str) -> Option<&'a NodeType> {
        space.find(&NodeId::new(2, path))
    }

    /// The value of the variable at `path` when it is a structure.
    fn property(space: &AddressSpace, path: &str) -> Option<ExtensionObject> {
        let Some(NodeType::Variable(v)) = node(space, path) else {
            return None;
        };
        match read(v).value {
            Some(Variant::ExtensionObject(o)) => Some(o),
            _ => None,
        }
    }

    fn read(v: &opcua::server::address_space::Variable) -> DataValue {
        v.value(
            opcua::types::TimestampsToReturn::Both,
            &opcua::types::NumericRange::None,
            &opcua::types::DataEncoding::Binary,
            0.0,
        )
    }

    #[test]
    fn one_folder_per_device_and_table_the_map_uses() {
        let (space, _, _) = built();
        let table = [
            ("Devices/plc", true),
            ("Devices/plc/coil", true),
            ("Devices/plc/input_register", true),
            ("Devices/plc/holding_register", true),
            ("Devices/plc/discrete_input", false),
            ("Controller/interlocks", true),
            ("ScanStatistics", true),
        ];
        for (path, exists) in table {
            assert_eq!(
                matches!(node(&space, path), Some(NodeType::Object(_))),
                exists,
                "{path}"
            );
        }
    }

    #[test]
    fn signals_carry_description_units_and_range_where_the_map_gives_them() {
        let (space, _, _) = built();
        // (signal path, description, unit property, range property)
        let table = [
            ("Devices/plc/coil/pump_on", "the pump", None, None),
            (
                "Devices/plc/input_register/level",
                "",
                Some("%"),
                Some((0.0, 100.0)),
            ),
            ("Devices/plc/holding_register/speed", "", Some("rpm"), None),
        ];
        for (path, description, unit, range) in table {
            let Some(NodeType::Variable(v)) = node(&space, path) else {
                panic!("{path}: no variable");
            };
            assert_eq!(
                v.description().map(|d| d.text.as_ref()),
                Some(description),
                "{path}"
            );
            assert!(!v.is_writable() && !v.is_user_writable(), "{path} writable");
            let shown_unit = property(&space, &format!("{path}/EngineeringUnits")).and_then(|o| {
                o.inner_as::<EUInformation>()
                    .map(|u| u.display_name.text.as_ref().to_owned())
            });
            assert_eq!(shown_unit.as_deref(), unit, "{path} unit");
            let shown_range = property(&space, &format!("{path}/EURange"))
                .and_then(|o| o.inner_as::<Range>().map(|r| (r.low, r.high)));
            assert_eq!(shown_range, range, "{path} range");
        }
    }

    #[test]
    fn every_published_variable_starts_waiting_for_its_first_value() {
        let (space, published, map) = built();
        let fields =
            DEVICE.len() + CONTROLLER.len() + 2 * values::interlock_names().count() + SCAN.len();
        assert_eq!(published.len(), map.signals().len() + fields);
        for p in &published {
            let Some(NodeType::Variable(v)) = space.find(&p.id) else {
                panic!("{:?}: no variable", p.id);
            };
            assert_eq!(
                read(v).status,
                Some(StatusCode::BadWaitingForInitialData),
                "{:?}",
                p.id
            );
        }
    }
}
