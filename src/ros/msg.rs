//! ROS 2 message types the node speaks, as serde structs laid out exactly as
//! their `.msg` definitions (CDR serialises fields in declaration order, so
//! order and types are the wire format).
//!
//! No maintained crate of ROS 2 message structs fits ros2-client 0.12
//! (ros2-interfaces-* generate for other clients and pull in hundreds of
//! types); these are hand-written, each one checked against the `.msg` file it
//! mirrors by `tests/msg_layout.rs` (the custom ones against `msg/`, the
//! standard ones against the `.msg` files shipped in the ROS 2 wheels of the
//! venv). Every struct knows its ROS type name and its field list through
//! [`RosMsg`], which is what that test compares.

use serde::de::{self, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

mod short_str;

/// The ROS 2 interface type of a Rust type, as written in a `.msg` file
/// (`float64`, `float64[16]`, `geometry_msgs/Point[]`, ...).
pub trait RosType {
    fn ros_type() -> String;
}

/// A message struct: its package, name and fields in order.
pub trait RosMsg: RosType {
    const PACKAGE: &'static str;
    const NAME: &'static str;
    /// `(field name, ROS type)` in declaration order.
    fn fields() -> Vec<(&'static str, String)>;
}

macro_rules! primitive {
    ($($t:ty => $n:literal),* $(,)?) => {
        $(impl RosType for $t { fn ros_type() -> String { $n.to_string() } })*
    };
}
primitive!(bool => "bool", u8 => "uint8", i8 => "int8", u16 => "uint16", i16 => "int16",
    u32 => "uint32", i32 => "int32", u64 => "uint64", i64 => "int64",
    f32 => "float32", f64 => "float64", String => "string");

impl<T: RosType, const N: usize> RosType for [T; N] {
    fn ros_type() -> String {
        format!("{}[{}]", T::ros_type(), N)
    }
}

impl<T: RosType> RosType for Vec<T> {
    fn ros_type() -> String {
        format!("{}[]", T::ros_type())
    }
}

/// A fixed-size `float64[N]` for sizes serde does not derive for (above 32),
/// serialised as a CDR array (no length prefix), like `[f64; N]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct F64Array<const N: usize>(pub [f64; N]);

impl<const N: usize> Default for F64Array<N> {
    fn default() -> Self {
        F64Array([0.0; N])
    }
}

impl<const N: usize> RosType for F64Array<N> {
    fn ros_type() -> String {
        format!("float64[{N}]")
    }
}

impl<const N: usize> Serialize for F64Array<N> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(N)?;
        for x in &self.0 {
            t.serialize_element(x)?;
        }
        t.end()
    }
}

impl<'de, const N: usize> Deserialize<'de> for F64Array<N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<const N: usize>;
        impl<'de, const N: usize> Visitor<'de> for V<N> {
            type Value = F64Array<N>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(f, "{N} float64 values")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                let mut out = [0.0; N];
                for (i, slot) in out.iter_mut().enumerate() {
                    *slot = seq
                        .next_element()?
                        .ok_or_else(|| de::Error::invalid_length(i, &self))?;
                }
                Ok(F64Array(out))
            }
        }
        d.deserialize_tuple(N, V::<N>)
    }
}

pub use short_str::{SHORT_STR_INLINE, ShortStr};

macro_rules! ros_msg {
    ($(#[$m:meta])* $name:ident = $pkg:literal / $ty:literal {
        $( $(#[$fm:meta])* $field:ident : $fty:ty ),* $(,)?
    }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        pub struct $name { $( $(#[$fm])* pub $field: $fty ),* }
        impl RosType for $name {
            fn ros_type() -> String { concat!($pkg, "/", $ty).to_string() }
        }
        impl RosMsg for $name {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $ty;
            fn fields() -> Vec<(&'static str, String)> {
                vec![ $( (stringify!($field).trim_start_matches("r#"), <$fty as RosType>::ros_type()) ),* ]
            }
        }
        impl ros2_client::Message for $name {}
    };
}

// --- builtin_interfaces, std_msgs ------------------------------------------------------

ros_msg!(
    /// builtin_interfaces/Time.
    #[derive(Copy)]
    Time = "builtin_interfaces" / "Time" { sec: i32, nanosec: u32 }
);

impl Time {
    pub fn from_nanos(ns: i64) -> Time {
        Time {
            sec: ns.div_euclid(1_000_000_000) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }
    pub fn now() -> Time {
        let d = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        Time {
            sec: d.as_secs() as i32,
            nanosec: d.subsec_nanos(),
        }
    }
    pub fn seconds(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
    pub fn nanos(&self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }
    pub fn is_zero(&self) -> bool {
        self.sec == 0 && self.nanosec == 0
    }
}

ros_msg!(
    /// builtin_interfaces/Duration.
    #[derive(Copy)]
    Duration = "builtin_interfaces" / "Duration" { sec: i32, nanosec: u32 }
);

ros_msg!(
    /// std_msgs/Header.
    Header = "std_msgs" / "Header" { stamp: Time, frame_id: ShortStr }
);

ros_msg!(
    /// std_msgs/ColorRGBA.
    #[derive(Copy)]
    ColorRGBA = "std_msgs" / "ColorRGBA" { r: f32, g: f32, b: f32, a: f32 }
);

// --- geometry_msgs ---------------------------------------------------------------------

ros_msg!(
    #[derive(Copy)]
    Vector3 = "geometry_msgs" / "Vector3" { x: f64, y: f64, z: f64 }
);
ros_msg!(
    #[derive(Copy)]
    Point = "geometry_msgs" / "Point" { x: f64, y: f64, z: f64 }
);
ros_msg!(
    /// geometry_msgs/Quaternion (note: `Default` is all zeros, not the identity).
    #[derive(Copy)]
    Quaternion = "geometry_msgs" / "Quaternion" { x: f64, y: f64, z: f64, w: f64 }
);
ros_msg!(
    #[derive(Copy)]
    Pose = "geometry_msgs" / "Pose" { position: Point, orientation: Quaternion }
);
ros_msg!(PoseStamped = "geometry_msgs" / "PoseStamped" { header: Header, pose: Pose });
ros_msg!(
    PoseWithCovariance = "geometry_msgs" / "PoseWithCovariance" {
        pose: Pose,
        /// Row-major 6x6 over (x, y, z, rot x, rot y, rot z).
        covariance: F64Array<36>,
    }
);
ros_msg!(
    PoseWithCovarianceStamped = "geometry_msgs" / "PoseWithCovarianceStamped" {
        header: Header,
        pose: PoseWithCovariance,
    }
);
ros_msg!(
    #[derive(Copy)]
    Twist = "geometry_msgs" / "Twist" { linear: Vector3, angular: Vector3 }
);
ros_msg!(TwistStamped = "geometry_msgs" / "TwistStamped" { header: Header, twist: Twist });
ros_msg!(
    #[derive(Copy)]
    Wrench = "geometry_msgs" / "Wrench" { force: Vector3, torque: Vector3 }
);
ros_msg!(WrenchStamped = "geometry_msgs" / "WrenchStamped" { header: Header, wrench: Wrench });
ros_msg!(
    #[derive(Copy)]
    Transform = "geometry_msgs" / "Transform" { translation: Vector3, rotation: Quaternion }
);
ros_msg!(
    TransformStamped = "geometry_msgs" / "TransformStamped" {
        header: Header,
        child_frame_id: ShortStr,
        transform: Transform,
    }
);

// --- tf2_msgs ----------------------------------------------------------------------------

ros_msg!(TFMessage = "tf2_msgs" / "TFMessage" { transforms: Vec<TransformStamped> });

// --- rosgraph_msgs ---------------------------------------------------------------------

ros_msg!(
    /// rosgraph_msgs/Clock: the simulated time under `use_sim_time`.
    #[derive(Copy)]
    Clock = "rosgraph_msgs" / "Clock" { clock: Time }
);

// --- diagnostic_msgs ---------------------------------------------------------------------

ros_msg!(KeyValue = "diagnostic_msgs" / "KeyValue" { key: String, value: String });
ros_msg!(
    DiagnosticStatus = "diagnostic_msgs" / "DiagnosticStatus" {
        /// `byte` in the .msg (OK=0, WARN=1, ERROR=2, STALE=3).
        level: u8,
        name: String,
        message: String,
        hardware_id: String,
        values: Vec<KeyValue>,
    }
);
impl DiagnosticStatus {
    pub const OK: u8 = 0;
    pub const WARN: u8 = 1;
    pub const ERROR: u8 = 2;
    pub const STALE: u8 = 3;
}
ros_msg!(
    DiagnosticArray = "diagnostic_msgs" / "DiagnosticArray" {
        header: Header,
        status: Vec<DiagnosticStatus>,
    }
);

// --- visualization_msgs (Jazzy/Kilted layout) ------------------------------------------

ros_msg!(
    CompressedImage = "sensor_msgs" / "CompressedImage" {
        header: Header,
        format: String,
        data: Vec<u8>,
    }
);
ros_msg!(
    #[derive(Copy)]
    UVCoordinate = "visualization_msgs" / "UVCoordinate" { u: f32, v: f32 }
);
ros_msg!(MeshFile = "visualization_msgs" / "MeshFile" { filename: String, data: Vec<u8> });
ros_msg!(
    Marker = "visualization_msgs" / "Marker" {
        header: Header,
        ns: String,
        id: i32,
        r#type: i32,
        action: i32,
        pose: Pose,
        scale: Vector3,
        color: ColorRGBA,
        lifetime: Duration,
        frame_locked: bool,
        points: Vec<Point>,
        colors: Vec<ColorRGBA>,
        texture_resource: String,
        texture: CompressedImage,
        uv_coordinates: Vec<UVCoordinate>,
        text: String,
        mesh_resource: String,
        mesh_file: MeshFile,
        mesh_use_embedded_materials: bool,
    }
);
impl Marker {
    pub const ARROW: i32 = 0;
    pub const CUBE: i32 = 1;
    pub const SPHERE: i32 = 2;
    pub const CYLINDER: i32 = 3;
    pub const TEXT_VIEW_FACING: i32 = 9;
    pub const ADD: i32 = 0;
    pub const DELETE: i32 = 2;
}
ros_msg!(MarkerArray = "visualization_msgs" / "MarkerArray" { markers: Vec<Marker> });

// --- std_srvs ------------------------------------------------------------------------------

ros_msg!(
    /// std_srvs/Trigger request: empty in the .srv; an empty ROS 2 struct has
    /// this one placeholder byte on the wire.
    TriggerRequest = "std_srvs" / "Trigger_Request" { structure_needs_at_least_one_member: u8 }
);
ros_msg!(TriggerResponse = "std_srvs" / "Trigger_Response" { success: bool, message: String });

// --- compliant_pivot_msgs --------------------------------------------------------------

ros_msg!(
    /// compliant_pivot_msgs/ContactState (msg/compliant_pivot_msgs/msg/ContactState.msg).
    ContactState = "compliant_pivot_msgs" / "ContactState" {
        header: Header,
        mode: u8,
        x_c: f64,
        theta_c: f64,
        f_c: f64,
        k_s: f64,
        covariance: [f64; 16],
        x_e: f64,
        y_e: f64,
        theta_e: f64,
        f_e: f64,
        tau_e: f64,
        innovation: [f64; 3],
        nis: f64,
        x_d: f64,
        theta_d: f64,
        f_d: f64,
        error: [f64; 3],
        command: [f64; 3],
        in_contact: bool,
        saturated: bool,
        force_guard: bool,
        adapting: bool,
        initialised: bool,
        health: u8,
        update: ShortStr,
        fault: String,
    }
);
impl ContactState {
    pub const MODE_IDLE: u8 = 0;
    pub const MODE_APPROACH: u8 = 1;
    pub const MODE_REGULATE: u8 = 2;
    pub const MODE_PIVOT: u8 = 3;
    pub const MODE_HOLD: u8 = 4;
    pub const MODE_FAULT: u8 = 5;
    pub const MODE_CALIBRATE: u8 = 6;
    pub const HEALTH_NIS: u8 = 1;
    pub const HEALTH_THETA_PINNED: u8 = 2;
    pub const HEALTH_KS_PINNED: u8 = 4;
    pub const HEALTH_FORCE: u8 = 8;
    pub const HEALTH_HEIGHT: u8 = 16;
    pub const HEALTH_SKIPPING: u8 = 32;
    pub const HEALTH_TANGENTIAL: u8 = 64;
}

ros_msg!(
    /// compliant_pivot_msgs/action/Manipulate goal.
    ManipulateGoal = "compliant_pivot_msgs" / "Manipulate_Goal" {
        mode: u8,
        approach: bool,
        x_d: f64,
        theta_d: f64,
        f_d: f64,
        duration: f64,
    }
);
impl ManipulateGoal {
    pub const MODE_REGULATE: u8 = 0;
    pub const MODE_PIVOT: u8 = 1;
}
ros_msg!(
    /// compliant_pivot_msgs/action/Manipulate result.
    ManipulateResult = "compliant_pivot_msgs" / "Manipulate_Result" {
        success: bool,
        message: String,
        final_state: ContactState,
    }
);
ros_msg!(
    /// compliant_pivot_msgs/action/Manipulate feedback.
    ManipulateFeedback = "compliant_pivot_msgs" / "Manipulate_Feedback" { state: ContactState }
);

ros_msg!(
    /// compliant_pivot_msgs/CalibratedValue (msg/compliant_pivot_msgs/msg/CalibratedValue.msg).
    CalibratedValue = "compliant_pivot_msgs" / "CalibratedValue" {
        name: String,
        value: Vec<f64>,
        std: Vec<f64>,
        frame: String,
    }
);
ros_msg!(
    /// compliant_pivot_msgs/action/Calibrate goal: zero (or empty) is the default.
    CalibrateGoal = "compliant_pivot_msgs" / "Calibrate_Goal" {
        parameter_file: String,
        rotation_angle: f64,
        rotation_speed: f64,
        settle_time: f64,
        dwell_time: f64,
        noise_time: f64,
        approach_speed: f64,
        max_descent: f64,
        contact_force: f64,
        force_levels: Vec<f64>,
        contact_turn: f64,
        working_force: f64,
        press_speed: f64,
        press_timeout: f64,
        timeout: f64,
    }
);
ros_msg!(
    /// compliant_pivot_msgs/action/Calibrate result.
    CalibrateResult = "compliant_pivot_msgs" / "Calibrate_Result" {
        success: bool,
        message: String,
        values: Vec<CalibratedValue>,
        parameters: String,
    }
);
ros_msg!(
    /// compliant_pivot_msgs/action/Calibrate feedback.
    CalibrateFeedback = "compliant_pivot_msgs" / "Calibrate_Feedback" {
        phase: String,
        index: u32,
        of: u32,
        holding: bool,
        elapsed: f64,
        push: f64,
    }
);

/// The identity quaternion.
pub const IDENTITY: Quaternion = Quaternion {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};

#[cfg(test)]
mod tests {
    use super::*;

    type Le = byteorder::LittleEndian;

    #[test]
    fn a_header_with_a_short_string_has_the_wire_format_of_std_msgs_header() {
        #[derive(Serialize)]
        struct StringHeader {
            stamp: Time,
            frame_id: String,
        }
        let h = Header {
            stamp: Time {
                sec: 12,
                nanosec: 345,
            },
            frame_id: "l_force_torque_link".into(),
        };
        let s = StringHeader {
            stamp: h.stamp,
            frame_id: "l_force_torque_link".to_string(),
        };
        let wire = cdr_encoding::to_vec::<_, Le>(&h).unwrap();
        assert_eq!(wire, cdr_encoding::to_vec::<_, Le>(&s).unwrap());
        let (back, _) = cdr_encoding::from_bytes::<Header, Le>(&wire).unwrap();
        assert_eq!(back, h);
        assert!(back.frame_id.is_inline());
    }
}
