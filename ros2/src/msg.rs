//! The ROS 2 messages the bridge speaks, as their DDS types: `diagnostic_msgs/msg/DiagnosticArray`
//! (published) and `std_msgs/msg/Float64MultiArray` (read by `live`), with the names ROS 2's
//! middleware gives them on the wire (topic `/x` is DDS topic `rt/x`; type `pkg/msg/T` is
//! `pkg::msg::dds_::T_`). Serialised as CDR, little-endian (the `cdr_encoding` serde format of
//! the DDS implementation): a struct is its fields in order, a string its length with the
//! terminating NUL then its bytes and the NUL, a sequence its length then its elements, ROS 2's
//! `byte` one octet.
use crate::error::Error;
use serde::{Deserialize, Serialize};

/// The DDS type name of `diagnostic_msgs/msg/DiagnosticArray`.
pub const DIAGNOSTIC_ARRAY_TYPE: &str = "diagnostic_msgs::msg::dds_::DiagnosticArray_";
/// The DDS type name of `std_msgs/msg/Float64MultiArray`.
pub const FLOAT64_MULTI_ARRAY_TYPE: &str = "std_msgs::msg::dds_::Float64MultiArray_";

/// `diagnostic_msgs/msg/DiagnosticStatus`'s levels (its `byte` constants).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// `OK` = 0.
    Ok,
    /// `WARN` = 1.
    Warn,
    /// `ERROR` = 2.
    Error,
    /// `STALE` = 3.
    Stale,
}

impl Level {
    /// The byte on the wire.
    pub const fn byte(self) -> u8 {
        match self {
            Level::Ok => 0,
            Level::Warn => 1,
            Level::Error => 2,
            Level::Stale => 3,
        }
    }
}

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second, below 10⁹.
    pub nanosec: u32,
}

impl Time {
    /// `seconds` (finite, ≥ 0) as a stamp, rounded to the nanosecond; saturates at `i32::MAX`
    /// seconds (the year 2038 of ROS 2's clock).
    pub fn from_secs(seconds: f64) -> Time {
        let d = std::time::Duration::try_from_secs_f64(seconds.max(0.0)).unwrap_or(std::time::Duration::MAX);
        match i32::try_from(d.as_secs()) {
            Ok(sec) => Time { sec, nanosec: d.subsec_nanos() },
            Err(_) => Time { sec: i32::MAX, nanosec: 999_999_999 },
        }
    }

    /// The system clock now (what ROS 2's `rclcpp::Clock().now()` stamps with).
    pub fn now() -> Time {
        let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        Time::from_secs(d.as_secs_f64())
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When.
    pub stamp: Time,
    /// Frame (empty: diagnostics have none).
    pub frame_id: String,
}

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    /// Name of the value.
    pub key: String,
    /// The value, as text.
    pub value: String,
}

impl KeyValue {
    /// `key` = `value` written with `Display`.
    pub fn new(key: &str, value: impl std::fmt::Display) -> KeyValue {
        KeyValue { key: key.to_owned(), value: value.to_string() }
    }
}

/// `diagnostic_msgs/msg/DiagnosticStatus`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// [`Level::byte`].
    pub level: u8,
    /// What is reported on (`gnrel/<component>`).
    pub name: String,
    /// A short human sentence.
    pub message: String,
    /// The hardware (the robot the blob was trained for).
    pub hardware_id: String,
    /// Key-values.
    pub values: Vec<KeyValue>,
}

/// `diagnostic_msgs/msg/DiagnosticArray`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Its stamp.
    pub header: Header,
    /// One status per component.
    pub status: Vec<DiagnosticStatus>,
}

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// Label.
    pub label: String,
    /// Size.
    pub size: u32,
    /// Stride.
    pub stride: u32,
}

/// `std_msgs/msg/MultiArrayLayout`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// Dimensions.
    pub dim: Vec<MultiArrayDimension>,
    /// Padding elements at the front of `data`.
    pub data_offset: u32,
}

/// `std_msgs/msg/Float64MultiArray`: `live`'s observation, `data` from `layout.data_offset`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// Layout (only `data_offset` is read).
    pub layout: MultiArrayLayout,
    /// The values.
    pub data: Vec<f64>,
}

/// The DDS topic of the ROS 2 topic `name` (`/diagnostics` → `rt/diagnostics`): an absolute ROS 2
/// name — `/`, then `/`-separated tokens of ASCII letters, digits and `_`, none starting with a
/// digit, no empty token, at most 200 bytes. Others are refused ([`Error::Flag`]).
pub fn dds_topic(name: &str) -> Result<String, Error> {
    let bad = |why: &str| Error::Flag(format!("--topic {name:?}: {why}; e.g. /diagnostics"));
    let rest = name.strip_prefix('/').ok_or_else(|| bad("a ROS 2 topic name is absolute (starts with /)"))?;
    if name.len() > 200 {
        return Err(bad("longer than 200 bytes"));
    }
    for token in rest.split('/') {
        let first = token.bytes().next().ok_or_else(|| bad("an empty name token"))?;
        if first.is_ascii_digit() || !token.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_') {
            return Err(bad("tokens are ASCII letters, digits and _, not starting with a digit"));
        }
    }
    Ok(format!("rt{name}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_names_map_to_dds_topics() {
        assert_eq!(dds_topic("/diagnostics").expect("valid"), "rt/diagnostics");
        assert_eq!(dds_topic("/gnrel/observation").expect("valid"), "rt/gnrel/observation");
        for bad in ["diagnostics", "/", "//x", "/x/", "/1x", "/x y", "/ä"] {
            assert!(dds_topic(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn stamps_round_to_the_nanosecond_and_saturate() {
        assert_eq!(Time::from_secs(10.05), Time { sec: 10, nanosec: 50_000_000 });
        assert_eq!(Time::from_secs(-1.0), Time { sec: 0, nanosec: 0 });
        assert_eq!(Time::from_secs(1e300).sec, i32::MAX);
        assert_eq!(Time::from_secs(f64::NAN), Time { sec: 0, nanosec: 0 });
    }

    #[test]
    fn a_status_serialises_as_ros2_cdr() {
        // One status with one key-value: the bytes ROS 2's CDR gives (sequence and string
        // lengths as u32, strings NUL-terminated, the level one octet, alignment to 4).
        let a = DiagnosticArray {
            header: Header { stamp: Time { sec: 1, nanosec: 2 }, frame_id: String::new() },
            status: vec![DiagnosticStatus {
                level: Level::Error.byte(),
                name: "n".into(),
                message: String::new(),
                hardware_id: "h".into(),
                values: vec![KeyValue::new("k", "v")],
            }],
        };
        let bytes = rustdds::cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&a).expect("serialises");
        #[rustfmt::skip]
        let want: Vec<u8> = vec![
            1, 0, 0, 0, 2, 0, 0, 0,          // stamp
            1, 0, 0, 0, 0, 0, 0, 0,          // frame_id "" (length 1: the NUL), padding
            1, 0, 0, 0,                      // one status
            2, 0, 0, 0,                      // level, padding
            2, 0, 0, 0, b'n', 0, 0, 0,       // name
            1, 0, 0, 0, 0, 0, 0, 0,          // message
            2, 0, 0, 0, b'h', 0, 0, 0,       // hardware_id
            1, 0, 0, 0,                      // one key-value
            2, 0, 0, 0, b'k', 0, 0, 0,
            2, 0, 0, 0, b'v', 0,
        ];
        assert_eq!(bytes, want);
    }
}
