//! The trajectory file format end to end: write, read back, and refuse bad files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rispa_core::trajectory::{Event, EventKind, Sample, Trajectory};
use rispa_core::units::{m_to_mm, pa_to_kpa, secs_to_nanos};
use rispa_mcap::mcap;
use rispa_mcap::{
    read, write_trajectory, Command, Error, LogLevel, Reference, Sensors, State, StateTopic,
    Timestamp, Topic, TrajectoryWriter,
};
use serde_json::Value;

/// An arbitrary start time with every digit in use (ns since the Unix epoch).
const START_NS: u64 = 1_765_432_100_123_456_789;
const RATE_HZ: f64 = 20.0;

/// A deterministic trajectory whose SPAs all differ, so that a swap shows.
fn synthetic(n: usize, count: usize) -> Trajectory {
    let r0_m = 0.025;
    let samples = (0..count)
        .map(|k| {
            let t = k as f64 / RATE_HZ;
            let per_spa =
                |f: &dyn Fn(f64) -> f64| (0..n).map(|i| f(i as f64)).collect::<Vec<f64>>();
            let occlusion = per_spa(&|i| 0.8 * (1.0 - (-t / (0.7 + 0.01 * i)).exp()));
            Sample {
                time_secs: t,
                reference_occlusion: per_spa(&|i| 0.8 - 0.01 * i),
                reference_displacement_m: per_spa(&|i| (0.8 - 0.01 * i) * r0_m),
                pressure_pa: per_spa(&|i| 80_000.0 + 1_234.5 * i - 300.0 * t),
                clamped: (0..n).map(|i| k < 2 && i == 1).collect(),
                displacement_m: occlusion.iter().map(|e| e * r0_m).collect(),
                velocity_m_per_s: per_spa(&|i| 0.0123 * (-t).exp() + 1e-4 * i),
                occlusion,
            }
        })
        .collect();
    let end_secs = (count.max(1) - 1) as f64 / RATE_HZ;
    Trajectory {
        lumen_radius_m: r0_m,
        spa_angles_rad: (0..n)
            .map(|i| std::f64::consts::TAU * i as f64 / n as f64)
            .collect(),
        rate_hz: RATE_HZ,
        samples,
        events: vec![
            // Deliberately out of order: the writer sorts them by time.
            Event {
                time_secs: end_secs,
                kind: EventKind::Stop,
                spa: None,
                message: "stop: end of trajectory".into(),
            },
            Event {
                time_secs: 0.0,
                kind: EventKind::Start,
                spa: None,
                message: "start: symmetric 80 %".into(),
            },
            Event {
                time_secs: 0.05,
                kind: EventKind::Clamp,
                spa: Some(1),
                message: "clamp: SPA 1 held at 140 kPa".into(),
            },
            Event {
                time_secs: 0.5,
                kind: EventKind::Fault,
                spa: Some(3),
                message: "fault: SPA 3 leaks".into(),
            },
            Event {
                time_secs: end_secs,
                kind: EventKind::Vent,
                spa: None,
                message: "vent: all channels to 0 kPa".into(),
            },
        ],
    }
}

fn metadata() -> BTreeMap<String, String> {
    BTreeMap::from([
        ("tool_version".to_string(), "rispa 0.1.0".to_string()),
        (
            "scenario".to_string(),
            r#"{"kind":"symmetric","occlusion":0.8}"#.to_string(),
        ),
        ("seed".to_string(), "42".to_string()),
    ])
}

const CONFIG_TOML: &[u8] = b"[model]\nmass_kg = 0.01\n";

fn write_synthetic(dir: &Path, name: &str, n: usize, count: usize) -> (PathBuf, Trajectory) {
    let trajectory = synthetic(n, count);
    let path = dir.join(name);
    let written = write_trajectory(
        &path,
        &trajectory,
        START_NS,
        &metadata(),
        &[("config.toml", "application/toml", CONFIG_TOML)],
    )
    .unwrap();
    assert_eq!(written, path);
    (path, trajectory)
}

/// The names of the files in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|entry| entry.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}

fn all_close(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| close(*x, *y))
}

fn stamp(time_secs: f64) -> Timestamp {
    Timestamp::from_nanos(START_NS + secs_to_nanos(time_secs))
}

#[test]
fn round_trip_keeps_every_field_in_edge_units() {
    let dir = tempfile::tempdir().unwrap();
    let (path, trajectory) = write_synthetic(dir.path(), "sym80.mcap", 5, 41);
    assert_eq!(listing(dir.path()), ["sym80.mcap"]);

    let recording = read(&path).unwrap();
    assert!(recording.has_summary);
    assert_eq!(recording.n_spas, Some(5));
    assert_eq!(recording.start_time_ns, START_NS);
    assert_eq!(recording.message_start_time_ns, Some(START_NS));
    assert_eq!(
        recording.message_end_time_ns,
        Some(START_NS + secs_to_nanos(2.0))
    );
    assert!(close(recording.duration_secs(), 2.0));
    for topic in [
        "/rispa/reference",
        "/rispa/command",
        "/rispa/state",
        "/rispa/scene",
    ] {
        assert_eq!(recording.topic_counts[topic], 41, "{topic}");
    }
    assert_eq!(recording.topic_counts["/rispa/log"], 5);
    assert_eq!(recording.scene_count, 41);
    assert!(recording.truth.is_empty() && recording.sensors.is_empty());

    for (k, sample) in trajectory.samples.iter().enumerate() {
        let reference = &recording.reference[k];
        let command = &recording.command[k];
        let state = &recording.state[k];
        for timestamp in [reference.timestamp, command.timestamp, state.timestamp] {
            assert_eq!(timestamp, stamp(sample.time_secs), "sample {k}");
        }
        assert_eq!(reference.data.occlusion, sample.reference_occlusion);
        let displacement_mm: Vec<f64> = sample
            .reference_displacement_m
            .iter()
            .map(|&q| m_to_mm(q))
            .collect();
        assert!(all_close(&reference.data.displacement_mm, &displacement_mm));
        let pressure_kpa: Vec<f64> = sample.pressure_pa.iter().map(|&p| pa_to_kpa(p)).collect();
        assert!(all_close(&command.data.pressure_kpa, &pressure_kpa));
        assert!(all_close(&state.data.pressure_kpa, &pressure_kpa));
        assert_eq!(state.data.occlusion, sample.occlusion);
        let q_mm: Vec<f64> = sample.displacement_m.iter().map(|&q| m_to_mm(q)).collect();
        assert!(all_close(&state.data.displacement_mm, &q_mm));
        let v_mm_s: Vec<f64> = sample
            .velocity_m_per_s
            .iter()
            .map(|&v| m_to_mm(v))
            .collect();
        assert!(all_close(&state.data.velocity_mm_s, &v_mm_s));
        assert_eq!(state.data.clamped, sample.clamped);
        assert_eq!(command.data.repeat, None);
    }
    assert!(close(recording.times_secs(&recording.command)[40], 2.0));
    assert_eq!(recording.command_matrix_kpa()[3].len(), 5);

    let rispa = &recording.metadata["rispa"];
    assert_eq!(rispa["tool_version"], "rispa 0.1.0");
    assert_eq!(rispa["seed"], "42");
    assert_eq!(rispa["start_time_ns"], START_NS.to_string());
    let ring = recording.ring.as_ref().unwrap();
    assert_eq!(ring.n_spas(), 5);
    assert!(close(ring.lumen_radius_m, 0.025));
    assert!(close(ring.frame_inner_radius_m, 0.026));
    assert!(close(ring.spa_angles_rad[2], trajectory.spa_angles_rad[2]));
    assert_eq!(recording.attachments.len(), 1);
    let attachment = &recording.attachments[0];
    assert_eq!(
        (attachment.name.as_str(), attachment.media_type.as_str()),
        ("config.toml", "application/toml")
    );
    assert_eq!(attachment.data, CONFIG_TOML);

    let back = recording.to_trajectory().unwrap();
    assert_eq!(back.samples.len(), 41);
    assert!(close(back.rate_hz, RATE_HZ));
    for (a, b) in back.samples.iter().zip(&trajectory.samples) {
        assert!((a.time_secs - b.time_secs).abs() < 1e-9);
        assert!(all_close(&a.pressure_pa, &b.pressure_pa));
        assert!(all_close(&a.displacement_m, &b.displacement_m));
        assert!(all_close(&a.velocity_m_per_s, &b.velocity_m_per_s));
        assert!(all_close(
            &a.reference_displacement_m,
            &b.reference_displacement_m
        ));
        assert_eq!(a.occlusion, b.occlusion);
        assert_eq!(a.clamped, b.clamped);
    }
    let kinds: Vec<(EventKind, Option<usize>)> =
        back.events.iter().map(|e| (e.kind, e.spa)).collect();
    assert_eq!(
        kinds,
        [
            (EventKind::Start, None),
            (EventKind::Clamp, Some(1)),
            (EventKind::Fault, Some(3)),
            (EventKind::Stop, None),
            (EventKind::Vent, None),
        ]
    );
}

#[test]
fn events_become_log_lines_with_foxglove_levels() {
    let dir = tempfile::tempdir().unwrap();
    let (path, _) = write_synthetic(dir.path(), "log.mcap", 5, 41);
    let recording = read(&path).unwrap();
    let lines: Vec<(LogLevel, &str, &str)> = recording
        .log
        .iter()
        .map(|l| (l.level, l.name.as_str(), l.message.as_str()))
        .collect();
    assert_eq!(
        lines,
        [
            (LogLevel::Info, "rispa.start", "start: symmetric 80 %"),
            (
                LogLevel::Warning,
                "rispa.clamp.spa1",
                "clamp: SPA 1 held at 140 kPa"
            ),
            (LogLevel::Error, "rispa.fault.spa3", "fault: SPA 3 leaks"),
            (LogLevel::Info, "rispa.stop", "stop: end of trajectory"),
            (LogLevel::Info, "rispa.vent", "vent: all channels to 0 kPa"),
        ]
    );
    assert_eq!(recording.log[2].timestamp, stamp(0.5));
    // The JSON holds Foxglove's integer levels.
    let raw = raw_messages(&path);
    let levels: Vec<i64> = raw
        .iter()
        .filter(|m| m.topic == "/rispa/log")
        .map(|m| m.json["level"].as_i64().unwrap())
        .collect();
    assert_eq!(levels, [2, 3, 4, 2, 2]);
}

struct RawMessage {
    topic: String,
    schema_name: String,
    log_time_ns: u64,
    publish_time_ns: u64,
    json: Value,
}

/// Every message of a file in file order, read with the mcap crate directly.
fn raw_messages(path: &Path) -> Vec<RawMessage> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|message| {
            let message = message.unwrap();
            RawMessage {
                topic: message.channel.topic.clone(),
                schema_name: message.channel.schema.as_ref().unwrap().name.clone(),
                log_time_ns: message.log_time,
                publish_time_ns: message.publish_time,
                json: serde_json::from_slice(&message.data).unwrap(),
            }
        })
        .collect()
}

fn json_time_ns(timestamp: &Value) -> u64 {
    timestamp["sec"].as_u64().unwrap() * 1_000_000_000 + timestamp["nsec"].as_u64().unwrap()
}

#[test]
fn all_channels_interleave_in_non_decreasing_log_time() {
    let dir = tempfile::tempdir().unwrap();
    let (path, _) = write_synthetic(dir.path(), "order.mcap", 5, 41);
    let messages = raw_messages(&path);
    assert_eq!(messages.len(), 4 * 41 + 5);
    let mut last_ns = 0;
    let mut topics_seen_in_first_sample = Vec::new();
    for message in &messages {
        assert!(
            message.log_time_ns >= last_ns,
            "{} goes back",
            message.topic
        );
        last_ns = message.log_time_ns;
        assert_eq!(message.publish_time_ns, message.log_time_ns);
        let expected = Topic::from_name(&message.topic).unwrap().schema_name();
        assert_eq!(message.schema_name, expected);
        let timestamp = if message.topic == "/rispa/scene" {
            let entities = message.json["entities"].as_array().unwrap();
            for entity in entities {
                assert_eq!(json_time_ns(&entity["timestamp"]), message.log_time_ns);
            }
            &entities[0]["timestamp"]
        } else {
            &message.json["timestamp"]
        };
        assert_eq!(
            json_time_ns(timestamp),
            message.log_time_ns,
            "{}",
            message.topic
        );
        if message.log_time_ns == START_NS {
            topics_seen_in_first_sample.push(message.topic.as_str());
        }
    }
    // The start event comes before the first sample's messages.
    assert_eq!(
        topics_seen_in_first_sample,
        [
            "/rispa/log",
            "/rispa/reference",
            "/rispa/command",
            "/rispa/state",
            "/rispa/scene"
        ]
    );

    // Chunked, zstd, and every index there.
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(!summary.chunk_indexes.is_empty());
    for chunk in &summary.chunk_indexes {
        assert_eq!(chunk.compression, "zstd");
    }
    assert!(summary
        .chunk_indexes
        .iter()
        .any(|c| !c.message_index_offsets.is_empty()));
    assert_eq!(summary.attachment_indexes.len(), 1);
    let names: Vec<&str> = summary
        .metadata_indexes
        .iter()
        .map(|m| m.name.as_str())
        .collect();
    assert_eq!(names, ["rispa", "rispa.ring"]);
    let stats = summary.stats.unwrap();
    assert_eq!(stats.message_count, 4 * 41 + 5);
    assert_eq!(stats.message_start_time, START_NS);
}

#[test]
fn the_writer_refuses_to_go_back_in_time_across_topics() {
    let dir = tempfile::tempdir().unwrap();
    let mut writer = TrajectoryWriter::create(dir.path().join("t.mcap"), START_NS).unwrap();
    let command = Command {
        pressure_kpa: vec![10.0; 3],
        repeat: None,
        phase: None,
    };
    let reference = Reference {
        occlusion: vec![0.4; 3],
        displacement_mm: vec![10.0; 3],
        repeat: None,
        phase: None,
    };
    writer.write_command(1.0, &command).unwrap();
    writer.write_reference(1.0, &reference).unwrap();
    let err = writer.write_reference(0.95, &reference).unwrap_err();
    assert!(
        matches!(&err, Error::TimeWentBack { topic, .. } if topic == "/rispa/reference"),
        "{err}"
    );
    let err = writer
        .write_log(0.5, LogLevel::Info, "rispa.test", "late")
        .unwrap_err();
    assert!(matches!(err, Error::TimeWentBack { .. }), "{err}");
    writer.write_command(1.05, &command).unwrap();
    writer.finish().unwrap();
}

fn a_few_commands(writer: &mut TrajectoryWriter, count: usize) {
    for k in 0..count {
        let command = Command {
            pressure_kpa: vec![k as f64, -(k as f64)],
            repeat: None,
            phase: None,
        };
        writer.write_command(k as f64 / RATE_HZ, &command).unwrap();
    }
}

#[test]
fn finish_and_drop_leave_a_finished_file_and_no_partial() {
    let dir = tempfile::tempdir().unwrap();

    let path = dir.path().join("finished.mcap");
    let mut writer = TrajectoryWriter::create(&path, START_NS).unwrap();
    a_few_commands(&mut writer, 10);
    // While writing, only the partial file exists.
    assert_eq!(listing(dir.path()), ["finished.mcap.partial"]);
    writer.finish().unwrap();
    assert_eq!(listing(dir.path()), ["finished.mcap"]);

    // Dropped without finish, as on an error path.
    let path = dir.path().join("dropped.mcap");
    let result: Result<(), Error> = (|| {
        let mut writer = TrajectoryWriter::create(&path, START_NS)?;
        a_few_commands(&mut writer, 7);
        writer.write_command(0.0, &Command::default())?;
        unreachable!("the late message above is refused");
    })();
    assert!(matches!(result, Err(Error::TimeWentBack { .. })));
    let recording = read(&path).unwrap();
    assert!(recording.has_summary);
    assert_eq!(recording.command.len(), 7);
    assert_eq!(
        recording.metadata["rispa"]["start_time_ns"],
        START_NS.to_string()
    );

    // Dropped while a panic unwinds, as on Ctrl-C handled by unwinding.
    let path = dir.path().join("panicked.mcap");
    let panicked = std::panic::catch_unwind(|| {
        let mut writer = TrajectoryWriter::create(&path, START_NS).unwrap();
        a_few_commands(&mut writer, 5);
        panic!("simulated failure mid-run");
    });
    assert!(panicked.is_err());
    assert_eq!(read(&path).unwrap().command.len(), 5);

    assert_eq!(
        listing(dir.path()),
        ["dropped.mcap", "finished.mcap", "panicked.mcap"]
    );
}

#[test]
fn a_hard_kill_leaves_only_a_partial_file_that_reads_as_truncated() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("killed.mcap");
    let mut writer = TrajectoryWriter::create(&path, START_NS).unwrap();
    a_few_commands(&mut writer, 20);
    writer.flush().unwrap();
    // No destructor runs on a hard kill.
    std::mem::forget(writer);
    assert_eq!(listing(dir.path()), ["killed.mcap.partial"]);
    let partial = dir.path().join("killed.mcap.partial");
    let err = read(&partial).unwrap_err();
    assert!(matches!(err, Error::Truncated { .. }), "{err}");
}

/// Writes an MCAP file with the given channels (topic, schema name, message encoding).
fn foreign_file(path: &Path, channels: &[(&str, &str, &str)]) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut writer = mcap::Writer::new(file).unwrap();
    for (topic, schema_name, encoding) in channels {
        let schema = writer.add_schema(schema_name, "jsonschema", b"{}").unwrap();
        let channel = writer
            .add_channel(schema, topic, encoding, &BTreeMap::new())
            .unwrap();
        for k in 0..3u32 {
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: k,
                log_time: u64::from(k),
                publish_time: u64::from(k),
            };
            writer
                .write_to_known_channel(&header, b"{\"data\": 1.0}")
                .unwrap();
        }
    }
    writer.finish().unwrap();
}

#[test]
fn foreign_mcap_files_are_rejected_in_one_line() {
    let dir = tempfile::tempdir().unwrap();

    let camera = dir.path().join("camera.mcap");
    foreign_file(
        &camera,
        &[("/camera/image", "foxglove.CompressedImage", "json")],
    );
    let err = read(&camera).unwrap_err();
    assert!(matches!(err, Error::NotRispa { .. }));
    assert_eq!(
        err.to_string(),
        format!(
            "{} is not a rispa trajectory: no /rispa/command channel",
            camera.display()
        )
    );

    let ros = dir.path().join("ros.mcap");
    foreign_file(&ros, &[("/rispa/command", "std_msgs/Float64", "json")]);
    let err = read(&ros).unwrap_err().to_string();
    assert!(
        err.ends_with("channel /rispa/command has schema std_msgs/Float64, expected rispa.Command"),
        "{err}"
    );

    let cdr = dir.path().join("cdr.mcap");
    foreign_file(&cdr, &[("/rispa/command", "rispa.Command", "cdr")]);
    let err = read(&cdr).unwrap_err().to_string();
    assert!(err.contains("encoded as \"cdr\", expected json"), "{err}");

    let text = dir.path().join("notes.mcap");
    std::fs::write(&text, "not an mcap file at all\n").unwrap();
    let err = read(&text).unwrap_err();
    assert!(matches!(err, Error::NotRispa { .. }), "{err}");

    for err in [
        read(&camera).unwrap_err(),
        read(&ros).unwrap_err(),
        read(&text).unwrap_err(),
    ] {
        assert!(!err.to_string().contains('\n'), "{err}");
    }
}

#[test]
fn truncated_and_corrupt_files_are_rejected_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let (path, _) = write_synthetic(dir.path(), "whole.mcap", 5, 41);
    let bytes = std::fs::read(&path).unwrap();

    let cut = dir.path().join("cut.mcap");
    for numerator in [1, 2, 3, 4, 5, 6] {
        let length = bytes.len() * numerator / 7;
        std::fs::write(&cut, &bytes[..length]).unwrap();
        let err = read(&cut).unwrap_err();
        assert!(
            matches!(err, Error::Truncated { .. }),
            "cut at {length}: {err}"
        );
        let text = err.to_string();
        assert!(
            text.starts_with(&format!("{} is truncated or corrupt: ", cut.display())),
            "{text}"
        );
        assert!(!text.contains('\n'), "{text}");
    }
    std::fs::write(&cut, &bytes[..bytes.len() - 1]).unwrap();
    assert!(matches!(read(&cut), Err(Error::Truncated { .. })));

    // One flipped byte inside a chunk: the chunk CRC catches it.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunk = summary
        .chunk_indexes
        .iter()
        .max_by_key(|c| c.chunk_length)
        .unwrap();
    let mut damaged = bytes.clone();
    let middle = usize::try_from(chunk.chunk_start_offset + chunk.chunk_length / 2).unwrap();
    damaged[middle] ^= 0x5a;
    let corrupt = dir.path().join("corrupt.mcap");
    std::fs::write(&corrupt, &damaged).unwrap();
    let err = read(&corrupt).unwrap_err();
    assert!(matches!(err, Error::Truncated { .. }), "{err}");
}

#[test]
fn a_file_without_summary_is_read_by_a_linear_scan() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("streamed.mcap");
    let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    let mut writer = mcap::WriteOptions::new()
        .emit_summary_records(false)
        .emit_summary_offsets(false)
        .emit_statistics(false)
        .emit_chunk_indexes(false)
        .emit_message_indexes(false)
        .emit_metadata_indexes(false)
        .emit_attachment_indexes(false)
        .create(file)
        .unwrap();
    let schema = writer
        .add_schema(
            "rispa.Command",
            "jsonschema",
            &rispa_mcap::schema::schema_bytes(Topic::Command),
        )
        .unwrap();
    let channel = writer
        .add_channel(schema, "/rispa/command", "json", &BTreeMap::new())
        .unwrap();
    for k in 0..4u32 {
        let time_ns = START_NS + u64::from(k) * 50_000_000;
        let json = serde_json::json!({
            "timestamp": {"sec": time_ns / 1_000_000_000, "nsec": time_ns % 1_000_000_000},
            "pressure_kpa": [f64::from(k), 2.0 * f64::from(k)],
        });
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: k,
            log_time: time_ns,
            publish_time: time_ns,
        };
        writer
            .write_to_known_channel(&header, &serde_json::to_vec(&json).unwrap())
            .unwrap();
    }
    writer
        .write_metadata(&mcap::records::Metadata {
            name: "rispa".into(),
            metadata: BTreeMap::from([("start_time_ns".to_string(), START_NS.to_string())]),
        })
        .unwrap();
    writer.finish().unwrap();
    drop(writer);

    assert_eq!(
        mcap::Summary::read(&std::fs::read(&path).unwrap()).unwrap(),
        None
    );
    let recording = read(&path).unwrap();
    assert!(!recording.has_summary);
    assert_eq!(recording.command.len(), 4);
    assert_eq!(recording.command[3].data.pressure_kpa, [3.0, 6.0]);
    assert_eq!(recording.start_time_ns, START_NS);
    assert_eq!(recording.n_spas, Some(2));
}

#[test]
fn rig_recordings_keep_repeats_sensors_and_truth() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut writer = TrajectoryWriter::create(&path, START_NS).unwrap();
    writer
        .set_metadata(
            "rispa",
            &BTreeMap::from([("rig".to_string(), "mock".to_string())]),
        )
        .unwrap();
    let repeat_secs = 1.0;
    for repeat in 0..3u32 {
        for k in 0..5 {
            let t = f64::from(repeat) * repeat_secs + k as f64 / RATE_HZ;
            let r = Some(repeat);
            writer
                .write_reference(
                    t,
                    &Reference {
                        occlusion: vec![0.6; 2],
                        displacement_mm: vec![15.0; 2],
                        repeat: r,
                        phase: None,
                    },
                )
                .unwrap();
            writer
                .write_command(
                    t,
                    &Command {
                        pressure_kpa: vec![60.0, 61.0],
                        repeat: r,
                        phase: None,
                    },
                )
                .unwrap();
            writer
                .write_sensors(
                    t,
                    &Sensors {
                        counts: vec![2_000 + k, 65_535],
                        occlusion: vec![0.59, 0.61],
                        pressure_kpa: vec![59.5, 60.5],
                        valid: Some(vec![true, k != 3]),
                        repeat: r,
                        phase: None,
                    },
                )
                .unwrap();
            writer
                .write_state(
                    StateTopic::Truth,
                    t,
                    &State {
                        occlusion: vec![0.6, 0.6],
                        displacement_mm: vec![15.0, 15.0],
                        velocity_mm_s: vec![0.0, 0.1],
                        pressure_kpa: vec![60.0, 61.0],
                        clamped: vec![false, false],
                        repeat: r,
                        phase: None,
                    },
                )
                .unwrap();
        }
    }
    writer
        .write_log(
            3.0,
            LogLevel::Info,
            "rispa.vent",
            "vent: all channels to 0 kPa",
        )
        .unwrap();
    let bad = Sensors {
        counts: vec![1, 2, 3],
        occlusion: vec![0.0; 3],
        pressure_kpa: vec![0.0; 3],
        valid: None,
        repeat: None,
        phase: None,
    };
    assert!(matches!(
        writer.write_sensors(3.0, &bad),
        Err(Error::DimensionMismatch {
            expected: 2,
            got: 3,
            ..
        })
    ));
    writer.finish().unwrap();

    let recording = read(&path).unwrap();
    assert_eq!(recording.repeats(), [0, 1, 2]);
    assert_eq!(recording.sensors.len(), 15);
    assert_eq!(recording.truth.len(), 15);
    assert!(recording.state.is_empty());
    assert_eq!(recording.sensors[3].data.valid, Some(vec![true, false]));
    assert_eq!(recording.sensors[14].data.counts, [2_004, 65_535]);
    assert_eq!(recording.truth[7].data.repeat, Some(1));
    assert_eq!(recording.truth[7].timestamp, stamp(1.0 + 2.0 / RATE_HZ));
    assert_eq!(recording.metadata["rispa"]["rig"], "mock");
    let vent = &recording.log[0];
    assert_eq!(vent.name, "rispa.vent");
    // file and line are those of the caller.
    assert!(vent.file.ends_with("mcap.rs"), "{}", vent.file);
    assert!(vent.line > 0);
}

#[test]
fn bad_trajectories_leave_no_file_behind() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.mcap");

    let mut short = synthetic(5, 10);
    short.samples[3].pressure_pa.pop();
    let err = write_trajectory(&path, &short, START_NS, &BTreeMap::new(), &[]).unwrap_err();
    assert!(
        matches!(&err, Error::DimensionMismatch { expected: 5, got: 4, what } if what.contains("pressure_pa")),
        "{err}"
    );

    let mut nan = synthetic(5, 10);
    nan.samples[2].velocity_m_per_s[4] = f64::NAN;
    let err = write_trajectory(&path, &nan, START_NS, &BTreeMap::new(), &[]).unwrap_err();
    assert!(matches!(err, Error::NotFinite { index: 4, .. }), "{err}");

    let mut backwards = synthetic(5, 10);
    backwards.samples[5].time_secs = 0.01;
    let err = write_trajectory(&path, &backwards, START_NS, &BTreeMap::new(), &[]).unwrap_err();
    assert!(matches!(err, Error::TimeWentBack { .. }), "{err}");

    let mut no_spa = synthetic(5, 10);
    no_spa.spa_angles_rad.clear();
    let err = write_trajectory(&path, &no_spa, START_NS, &BTreeMap::new(), &[]).unwrap_err();
    assert!(matches!(err, Error::InvalidInput { .. }), "{err}");

    assert!(listing(dir.path()).is_empty(), "{:?}", listing(dir.path()));

    let missing = dir.path().join("no-such-dir").join("x.mcap");
    let err =
        write_trajectory(&missing, &synthetic(5, 3), START_NS, &BTreeMap::new(), &[]).unwrap_err();
    assert!(matches!(err, Error::Io { .. }), "{err}");
    let text = err.to_string();
    assert!(text.contains("no-such-dir"), "{text}");
    assert!(!text.contains('\n'));
}

#[test]
fn the_scene_draws_the_ring_in_metres() {
    let dir = tempfile::tempdir().unwrap();
    let (path, trajectory) = write_synthetic(dir.path(), "scene.mcap", 5, 41);
    let scenes: Vec<RawMessage> = raw_messages(&path)
        .into_iter()
        .filter(|m| m.topic == "/rispa/scene")
        .collect();
    assert_eq!(scenes.len(), 41);
    let last = &scenes[40].json;
    let sample = &trajectory.samples[40];
    let entities = last["entities"].as_array().unwrap();
    let ids: Vec<&str> = entities.iter().map(|e| e["id"].as_str().unwrap()).collect();
    assert_eq!(
        ids,
        [
            "frame",
            "relaxed_lumen",
            "spa/0",
            "spa/1",
            "spa/2",
            "spa/3",
            "spa/4",
            "lumen"
        ]
    );
    for entity in entities {
        assert_eq!(entity["frame_id"], "rispa");
    }
    let frame_point = &entities[0]["lines"][0]["points"][0];
    assert!(close(frame_point["x"].as_f64().unwrap(), 0.026));
    assert_eq!(entities[0]["lines"][0]["type"], 1);
    for i in 0..5 {
        let tip = &entities[2 + i]["spheres"][0]["pose"]["position"];
        let radius_m = 0.025 - sample.displacement_m[i];
        let angle = trajectory.spa_angles_rad[i];
        // The scene is drawn to a micrometre.
        let micrometre = |a: f64, b: f64| (a - b).abs() <= 0.5e-6 + 1e-15;
        assert!(micrometre(
            tip["x"].as_f64().unwrap(),
            radius_m * angle.cos()
        ));
        assert!(micrometre(
            tip["y"].as_f64().unwrap(),
            radius_m * angle.sin()
        ));
    }
    let lumen = &entities[7]["lines"][0];
    assert_eq!(lumen["type"], 1);
    assert_eq!(lumen["points"].as_array().unwrap().len(), 5);
    // The SPAs change colour as they close: relaxed at the start, red-ish at 80 %.
    let first_red = scenes[0].json["entities"][2]["spheres"][0]["color"]["r"]
        .as_f64()
        .unwrap();
    let last_red = entities[2]["spheres"][0]["color"]["r"].as_f64().unwrap();
    assert!(last_red > first_red, "{first_red} -> {last_red}");
}
