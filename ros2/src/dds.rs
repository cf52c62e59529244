//! The DDS side (RustDDS, a pure-Rust implementation of DDS and RTPS, which ROS 2's middleware
//! speaks): a participant on a ROS 2 domain, a writer of `DiagnosticArray` on a ROS 2 topic with
//! ROS 2's default QoS, and a reader of `Float64MultiArray`.
//!
//! # QoS
//! The writer: reliable, volatile, keep-last 10 — `rclcpp::QoS(10)`, ROS 2's default profile.
//! ROS 2's `/diagnostics` publishers use it (`diagnostic_updater` with depth 1; the depth is the
//! writer's own and takes no part in matching) and its subscribers (the diagnostic aggregator,
//! `rqt_robot_monitor`) request reliable or best-effort, volatile, which a reliable volatile writer
//! matches. The observation reader: best-effort, volatile, keep-last 10, which matches both
//! a default (reliable) publisher and a sensor-data (best-effort) one.
use crate::error::Error;
use crate::msg::{DIAGNOSTIC_ARRAY_TYPE, DiagnosticArray, FLOAT64_MULTI_ARRAY_TYPE, Float64MultiArray, dds_topic};
use rustdds::no_key::{DataReader, DataWriter};
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{
    CDRDeserializerAdapter, CDRSerializerAdapter, DataWriterStatus, DomainParticipant, DomainParticipantBuilder, QosPolicies,
    QosPolicyBuilder,
};
use rustdds::{StatusEvented, TopicKind};
use std::net::{IpAddr, Ipv4Addr};
use std::time::{Duration, Instant};

/// The depth of the writer's keep-last history (ROS 2's default profile's).
pub const HISTORY_DEPTH: i32 = 10;
/// The largest domain id whose RTPS ports (7400 + 250·id + …) fit in 16 bits.
pub const MAX_DOMAIN: u16 = 232;
/// How long a matched writer waits before its first sample, so that the subscriber has matched
/// it too: discovery has no handshake, and a volatile reader drops what a writer it does not yet
/// know sends.
pub const SETTLE: Duration = Duration::from_millis(500);

/// How long the end of a run waits for every subscriber's acknowledgements.
pub const FLUSH: Duration = Duration::from_secs(5);

/// Where the participant lives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Network {
    /// The ROS 2 domain (`ROS_DOMAIN_ID`), at most [`MAX_DOMAIN`].
    pub domain: u16,
    /// The only interface used for multicast and announced to peers (`None`: every interface).
    /// Peers on the same host are found over loopback unicast in any case.
    pub interface: Option<Ipv4Addr>,
}

/// A participant on `net`'s domain.
pub fn participant(net: Network) -> Result<DomainParticipant, Error> {
    if net.domain > MAX_DOMAIN {
        return Err(Error::Flag(format!("--domain {}: at most {MAX_DOMAIN} (RTPS ports are 16 bits)", net.domain)));
    }
    let mut b = DomainParticipantBuilder::new(net.domain);
    if let Some(ip) = net.interface {
        b = b.with_only_networks([IpAddr::V4(ip)]);
    }
    b.build().map_err(|e| Error::dds("creating the domain participant", e))
}

fn qos(reliability: Reliability) -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(reliability)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: HISTORY_DEPTH })
        .build()
}

/// The writer of `DiagnosticArray` on one ROS 2 topic.
pub struct DiagnosticsWriter {
    writer: DataWriter<DiagnosticArray, CDRSerializerAdapter<DiagnosticArray>>,
    topic: String,
    domain: u16,
    matched: i32,
}

impl DiagnosticsWriter {
    /// A writer on the ROS 2 topic `ros_topic` (e.g. `/diagnostics`) of `dp`'s domain.
    pub fn new(dp: &DomainParticipant, ros_topic: &str) -> Result<Self, Error> {
        let name = dds_topic(ros_topic)?;
        let qos = qos(Reliability::Reliable { max_blocking_time: rustdds::Duration::from_millis(100) });
        let topic = dp
            .create_topic(name.clone(), DIAGNOSTIC_ARRAY_TYPE.to_owned(), &qos, TopicKind::NoKey)
            .map_err(|e| Error::dds("creating the topic", e))?;
        let publisher = dp.create_publisher(&qos).map_err(|e| Error::dds("creating the publisher", e))?;
        let writer =
            publisher.create_datawriter_no_key_cdr::<DiagnosticArray>(&topic, None).map_err(|e| Error::dds("creating the writer", e))?;
        Ok(DiagnosticsWriter { writer, topic: name, domain: dp.domain_id(), matched: 0 })
    }

    /// Subscriptions matched now (as the writer's status events told so far).
    pub fn matched(&mut self) -> i32 {
        while let Some(e) = self.writer.try_recv_status() {
            if let DataWriterStatus::PublicationMatched { current, .. } = e {
                self.matched = current.count();
            }
        }
        self.matched
    }

    /// Waits until `n` subscriptions have matched, then [`SETTLE`]; refused after `timeout`.
    pub fn wait_for(&mut self, n: u32, timeout: Duration) -> Result<(), Error> {
        if n == 0 {
            return Ok(());
        }
        let start = Instant::now();
        while self.matched() < i32::try_from(n).unwrap_or(i32::MAX) {
            if start.elapsed() >= timeout {
                return Err(Error::NoSubscriber {
                    topic: self.topic.clone(),
                    domain: self.domain,
                    matched: self.matched,
                    wanted: n,
                    seconds: timeout.as_secs_f64(),
                });
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        std::thread::sleep(SETTLE);
        Ok(())
    }

    /// Publishes one array.
    pub fn write(&self, a: DiagnosticArray) -> Result<(), Error> {
        self.writer.write(a, None).map_err(|e| Error::dds("writing a sample", e))
    }

    /// Waits until every matched reliable subscriber acknowledged what was written, at most
    /// `timeout`; whether they all did.
    pub fn flush(&self, timeout: Duration) -> Result<bool, Error> {
        self.writer.wait_for_acknowledgments(timeout).map_err(|e| Error::dds("waiting for acknowledgements", e))
    }

    /// The DDS topic written.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

/// The reader of `Float64MultiArray` on one ROS 2 topic.
pub struct ObservationReader {
    reader: DataReader<Float64MultiArray, CDRDeserializerAdapter<Float64MultiArray>>,
}

impl ObservationReader {
    /// A reader of the ROS 2 topic `ros_topic` (e.g. `/gnrel/observation`) of `dp`'s domain.
    pub fn new(dp: &DomainParticipant, ros_topic: &str) -> Result<Self, Error> {
        let name = dds_topic(ros_topic)?;
        let qos = qos(Reliability::BestEffort);
        let topic = dp
            .create_topic(name, FLOAT64_MULTI_ARRAY_TYPE.to_owned(), &qos, TopicKind::NoKey)
            .map_err(|e| Error::dds("creating the topic", e))?;
        let subscriber = dp.create_subscriber(&qos).map_err(|e| Error::dds("creating the subscriber", e))?;
        let reader =
            subscriber.create_datareader_no_key_cdr::<Float64MultiArray>(&topic, None).map_err(|e| Error::dds("creating the reader", e))?;
        Ok(ObservationReader { reader })
    }

    /// The next observation received, if any: `Ok(None)` when none is waiting, `Err` with the
    /// reason for a sample that did not decode (dropped).
    pub fn take(&mut self) -> Result<Option<Float64MultiArray>, String> {
        match self.reader.take_next_sample() {
            Ok(Some(s)) => Ok(Some(s.into_value())),
            Ok(None) => Ok(None),
            Err(e) => Err(format!("{e:?}")),
        }
    }
}
