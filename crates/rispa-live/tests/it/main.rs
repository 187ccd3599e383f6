//! The live view through a real WebSocket client: what it advertises, what a
//! subscriber receives while a writer records, unsubscribing, a client
//! without the subprotocol, clients that misbehave, stopping, and a refused
//! address.

mod client;

use std::collections::BTreeMap;
use std::io::Write;
use std::net::TcpStream;
use std::time::Duration;

use rispa_live::{Error, LiveServer};
use rispa_mcap::mcap::MessageStream;
use rispa_mcap::{
    rig_scene, schema_bytes, Command, RingGeometry, SceneUpdate, Sensors, Stamped, Timestamp,
    Topic, TrajectoryWriter,
};

use client::{Client, MessageData};

/// The start of the recording (ns since the Unix epoch).
const START_TIME_NS: u64 = 1_700_000_000_000_000_000;

/// How often, and how many times, to look whether a subscription took effect.
const POLL_INTERVAL: Duration = Duration::from_millis(10);
const MAX_POLLS: usize = 1000;

/// A two-SPA ring.
fn ring() -> RingGeometry {
    RingGeometry::new(0.02, 0.025, vec![0.0, std::f64::consts::PI]).unwrap()
}

/// Sensor readings that differ with `k`.
fn sensors(k: u32) -> Sensors {
    Sensors {
        counts: vec![100 + k, 200 + k],
        occlusion: vec![0.1 * f64::from(k), 0.2],
        pressure_kpa: vec![10.0, 12.5 + f64::from(k)],
        valid: Some(vec![true, k == 0]),
        repeat: Some(0),
        ..Sensors::default()
    }
}

/// Tip displacements of the scene: measured, true, reference (m).
const MEASURED_M: [f64; 2] = [0.001, 0.002];
const TRUTH_M: [f64; 2] = [0.0011, 0.0019];
const REFERENCE_M: [f64; 2] = [0.0015, 0.0015];

/// The channel id of each topic, from the `advertise` ops, each checked
/// against the file's topic, schema and encodings.
fn read_advertised(client: &mut Client) -> BTreeMap<Topic, u64> {
    let mut channels = BTreeMap::new();
    while channels.len() < Topic::ALL.len() {
        let op = client.next_op();
        if op["op"] != "advertise" {
            continue;
        }
        for channel in op["channels"].as_array().unwrap() {
            let topic = Topic::from_name(channel["topic"].as_str().unwrap()).unwrap();
            assert_eq!(channel["encoding"], "json", "{topic:?}");
            assert_eq!(channel["schemaName"], topic.schema_name());
            assert_eq!(channel["schemaEncoding"], "jsonschema", "{topic:?}");
            let schema = channel["schema"].as_str().unwrap();
            assert_eq!(schema.as_bytes(), schema_bytes(topic), "{topic:?}");
            channels.insert(topic, channel["id"].as_u64().unwrap());
        }
    }
    channels
}

/// Waits until the server has a subscriber on each of `topics`.
fn wait_for_subscribers(server: &LiveServer, topics: &[Topic]) {
    for _ in 0..MAX_POLLS {
        if topics.iter().all(|&topic| server.has_subscribers(topic)) {
            return;
        }
        std::thread::sleep(POLL_INTERVAL);
    }
    panic!("the subscriptions to {topics:?} never took effect");
}

/// Waits until no client is subscribed to `topic`.
fn wait_for_no_subscriber(server: &LiveServer, topic: Topic) {
    for _ in 0..MAX_POLLS {
        if !server.has_subscribers(topic) {
            return;
        }
        std::thread::sleep(POLL_INTERVAL);
    }
    panic!("{topic:?} kept a subscriber");
}

/// A client that has read the greeting; returns it with the channel ids.
fn greeted_client(server: &LiveServer) -> (Client, BTreeMap<Topic, u64>) {
    let mut client = Client::connect(server.local_addr());
    let info = client.next_op();
    assert_eq!(info["op"], "serverInfo", "{info}");
    let channels = read_advertised(&mut client);
    (client, channels)
}

/// Records a short run through a writer teed to `server`; returns the file's
/// messages on `topic` as a subscriber would get them (log time, bytes).
fn record(server: &LiveServer) -> BTreeMap<Topic, Vec<(u64, Vec<u8>)>> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("live.mcap");
    let mut writer = TrajectoryWriter::create(&path, START_TIME_NS).unwrap();
    writer.set_tee(Some(server.tee()));
    let ring = ring();
    writer.write_sensors(0.0, &sensors(0)).unwrap();
    writer
        .write_rig_scene(0.0, &ring, &MEASURED_M, Some(&TRUTH_M), Some(&REFERENCE_M))
        .unwrap();
    // Nobody subscribed to the command: it must not reach the client.
    let command = Command {
        pressure_kpa: vec![10.0, 11.0],
        ..Command::default()
    };
    writer.write_command(0.05, &command).unwrap();
    writer.write_sensors(0.1, &sensors(1)).unwrap();
    writer.finish().unwrap();

    let bytes = std::fs::read(&path).unwrap();
    let mut in_file: BTreeMap<Topic, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for message in MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let topic = Topic::from_name(&message.channel.topic).unwrap();
        in_file
            .entry(topic)
            .or_default()
            .push((message.log_time, message.data.into_owned()));
    }
    in_file
}

/// The frames of one subscription, as (log time, bytes).
fn frames_of(frames: &[MessageData], subscription_id: u32) -> Vec<(u64, Vec<u8>)> {
    frames
        .iter()
        .filter(|frame| frame.subscription_id == subscription_id)
        .map(|frame| (frame.log_time_ns, frame.payload.clone()))
        .collect()
}

/// A subscriber to the scene and the sensors receives every message written
/// on them, with the bytes and log times of the file, and nothing else.
#[test]
fn a_subscriber_receives_what_the_writer_writes() {
    const SCENE: u32 = 1;
    const SENSORS: u32 = 2;
    let server = LiveServer::start("127.0.0.1:0".parse().unwrap()).unwrap();
    let mut client = Client::connect(server.local_addr());
    let info = client.next_op();
    assert_eq!(info["op"], "serverInfo", "{info}");
    assert_eq!(info["name"], "rispa", "{info}");
    let channels = read_advertised(&mut client);
    client.subscribe(&[
        (SCENE, channels[&Topic::Scene]),
        (SENSORS, channels[&Topic::Sensors]),
    ]);
    wait_for_subscribers(&server, &[Topic::Scene, Topic::Sensors]);
    assert!(!server.has_subscribers(Topic::Command));

    let in_file = record(&server);
    // Two sensor readings and one scene; the command, written before the
    // second reading, would have come before it.
    let frames = client.message_data(3);
    assert_eq!(frames_of(&frames, SENSORS), in_file[&Topic::Sensors]);
    assert_eq!(frames_of(&frames, SCENE), in_file[&Topic::Scene]);
    assert_eq!(
        frames_of(&frames, SENSORS).len() + frames_of(&frames, SCENE).len(),
        3
    );

    let readings: Vec<Stamped<Sensors>> = frames_of(&frames, SENSORS)
        .iter()
        .map(|(_, json)| serde_json::from_slice(json).unwrap())
        .collect();
    assert_eq!(readings[0].data, sensors(0));
    assert_eq!(readings[1].data, sensors(1));
    assert_eq!(
        readings[1].timestamp.to_nanos(),
        START_TIME_NS + 100_000_000
    );
    let (scene_time_ns, scene_json) = &frames_of(&frames, SCENE)[0];
    assert_eq!(*scene_time_ns, START_TIME_NS);
    let scene: SceneUpdate = serde_json::from_slice(scene_json).unwrap();
    let drawn = rig_scene(
        &ring(),
        &MEASURED_M,
        Some(&TRUTH_M),
        Some(&REFERENCE_M),
        Timestamp::from_nanos(START_TIME_NS),
    )
    .unwrap();
    assert_eq!(scene, drawn);

    client.unsubscribe(&[SENSORS]);
    wait_for_no_subscriber(&server, Topic::Sensors);
    assert!(server.has_subscribers(Topic::Scene));
    server.stop();
}

/// The greeting has every field of the spec's `serverInfo`.
#[test]
fn the_server_info_declares_no_capability() {
    let server = LiveServer::start("127.0.0.1:0".parse().unwrap()).unwrap();
    let mut client = Client::connect(server.local_addr());
    let info = client.next_op();
    assert_eq!(info["op"], "serverInfo", "{info}");
    assert_eq!(info["name"], "rispa", "{info}");
    assert_eq!(info["capabilities"], serde_json::json!([]), "{info}");
    assert_eq!(info["supportedEncodings"], serde_json::json!([]), "{info}");
    assert_eq!(info["metadata"], serde_json::json!({}), "{info}");
    assert!(info["sessionId"].is_string(), "{info}");
}

/// A client offering other subprotocols, or none, gets 400 Bad Request;
/// one offering ours among others gets ours.
#[test]
fn a_client_without_the_subprotocol_is_refused() {
    let server = LiveServer::start("127.0.0.1:0".parse().unwrap()).unwrap();
    for offered in [None, Some("foxglove.sdk.v1")] {
        match Client::offering(server.local_addr(), offered) {
            Err(tungstenite::Error::Http(response)) => {
                assert_eq!(response.status(), 400, "offering {offered:?}");
                let body = String::from_utf8(response.body().clone().unwrap()).unwrap();
                assert!(body.contains(client::SUBPROTOCOL), "{body}");
            }
            Err(err) => panic!("offering {offered:?}: {err}"),
            Ok(_) => panic!("offering {offered:?}: accepted"),
        }
    }
    let mut client = Client::offering(
        server.local_addr(),
        Some("foxglove.sdk.v1, foxglove.websocket.v1"),
    )
    .unwrap();
    assert_eq!(client.next_op()["op"], "serverInfo");
}

/// Garbage text is answered with a warning and the client is still served;
/// clients that hang up abruptly (after subscribing, or in the middle of an
/// HTTP request) leave the server serving the next client.
#[test]
fn misbehaving_clients_do_not_stop_the_server() {
    const SENSORS: u32 = 9;
    let server = LiveServer::start("127.0.0.1:0".parse().unwrap()).unwrap();

    let (mut rude, channels) = greeted_client(&server);
    rude.send_text("this is not JSON {");
    let status = rude.next_op();
    assert_eq!(status["op"], "status", "{status}");
    assert_eq!(status["level"], 1, "{status}");
    rude.send_text(r#"{"op": "subscribe", "subscriptions": "all"}"#);
    assert_eq!(rude.next_op()["op"], "status");
    rude.send_text(r#"{"op": "fetchAsset", "uri": "package://x", "requestId": 1}"#);
    rude.subscribe(&[(SENSORS, channels[&Topic::Sensors]), (SENSORS + 1, 999)]);
    let status = rude.next_op();
    assert_eq!(
        status["op"], "status",
        "a subscription to no channel: {status}"
    );
    wait_for_subscribers(&server, &[Topic::Sensors]);
    // Gone without a Close frame.
    drop(rude);
    wait_for_no_subscriber(&server, Topic::Sensors);

    let mut half = TcpStream::connect(server.local_addr()).unwrap();
    half.write_all(b"GET / HTTP/1.1\r\nUpgrade: websock")
        .unwrap();
    drop(half);

    let (mut polite, channels) = greeted_client(&server);
    polite.subscribe(&[(SENSORS, channels[&Topic::Sensors])]);
    wait_for_subscribers(&server, &[Topic::Sensors]);
    let in_file = record(&server);
    let frames = polite.message_data(2);
    assert_eq!(frames_of(&frames, SENSORS), in_file[&Topic::Sensors]);
    server.stop();
}

/// Stops `server` on another thread; fails (instead of hanging) if that
/// does not return within a generous bound.
fn stop_or_fail(server: LiveServer) {
    let (done, stopped) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        server.stop();
        let _ = done.send(());
    });
    stopped
        .recv_timeout(STOP_BOUND)
        .expect("stop() did not return");
}

/// How long `stop()` may take in a test before it counts as hung (it cuts a
/// client after 2 s).
const STOP_BOUND: Duration = Duration::from_secs(60);

/// A client that subscribes and then never reads neither holds up the
/// writer (every message still goes into the file) nor the stop; it gets
/// fewer messages than were written, then the close.
#[test]
fn a_client_that_does_not_read_holds_up_nothing() {
    const SPAS: usize = 200;
    const READINGS: u32 = 2000;
    let server = LiveServer::start("127.0.0.1:0".parse().unwrap()).unwrap();
    let (mut client, channels) = greeted_client(&server);
    client.subscribe(&[(1, channels[&Topic::Sensors])]);
    wait_for_subscribers(&server, &[Topic::Sensors]);

    // About 12 kB a reading, 24 MB in all: more than the socket buffers hold.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("big.mcap");
    let mut writer = TrajectoryWriter::create(&path, START_TIME_NS).unwrap();
    writer.set_tee(Some(server.tee()));
    for k in 0..READINGS {
        let reading = Sensors {
            counts: vec![1000 + k; SPAS],
            occlusion: vec![0.123_456_789; SPAS],
            pressure_kpa: vec![12.345_678_9; SPAS],
            ..Sensors::default()
        };
        writer
            .write_sensors(f64::from(k) * 0.001, &reading)
            .unwrap();
    }
    writer.finish().unwrap();
    let in_file = MessageStream::new(&std::fs::read(&path).unwrap())
        .unwrap()
        .count();
    assert_eq!(in_file, READINGS as usize);

    stop_or_fail(server);
    let received = client.count_until_closed();
    assert!(received < READINGS as usize, "{received} of {READINGS}");
}

/// Stopping the server closes its connections (a client sees the close,
/// not a read timeout), and dropping it does too.
#[test]
fn stopping_closes_the_clients() {
    let server = LiveServer::start("127.0.0.1:0".parse().unwrap()).unwrap();
    let (mut client, channels) = greeted_client(&server);
    client.subscribe(&[(1, channels[&Topic::Scene])]);
    wait_for_subscribers(&server, &[Topic::Scene]);
    server.stop();
    client.expect_close();

    let server = LiveServer::start("127.0.0.1:0".parse().unwrap()).unwrap();
    let mut client = Client::connect(server.local_addr());
    assert_eq!(client.next_op()["op"], "serverInfo");
    drop(server);
    client.expect_close();
}

/// A second live view on a port the first holds is refused with one line
/// that names the address; the first keeps serving.
#[test]
fn a_port_in_use_is_a_one_line_error() {
    let first = LiveServer::start("127.0.0.1:0".parse().unwrap()).unwrap();
    let addr = first.local_addr();
    let err = LiveServer::start(addr).unwrap_err();
    assert!(matches!(err, Error::Bind { .. }), "{err:?}");
    assert_eq!(
        err.to_string(),
        format!("cannot serve the live view on {addr}: address in use")
    );
    let mut client = Client::connect(addr);
    assert_eq!(client.next_op()["op"], "serverInfo");
}
