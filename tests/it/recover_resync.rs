//! `rispa recover` on recordings damaged at random chunks: flipped bytes,
//! corrupted lengths, a cut end. Every message of every intact chunk comes
//! back, nothing else does (no message is invented or doubled); a file whose
//! chunks claim to decompress to far more than it could hold is refused at
//! once; a PNG beyond the cap is refused before anything is drawn.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use rispa::mcap::recover::recover;
use rispa::mcap::{Command, TrajectoryWriter};

/// Messages per chunk of the test recordings.
const PER_CHUNK: usize = 20;
/// Time zero of the test recordings (ns since the Unix epoch).
const START_NS: u64 = 1_700_000_000_000_000_000;

/// The command of message `k`: its index, so a restored message names itself.
fn command(k: usize) -> Command {
    Command {
        pressure_kpa: vec![k as f64, -(k as f64), 0.5],
        repeat: None,
        phase: None,
    }
}

/// Writes `chunks` chunks of [`PER_CHUNK`] commands at `path`; finished, or
/// left as a killed writer leaves it (returns the file that holds the bytes).
fn recording(path: &Path, chunks: usize, finished: bool) -> PathBuf {
    let mut writer = TrajectoryWriter::create(path, 1_700_000_000_000_000_000).unwrap();
    let mut metadata = std::collections::BTreeMap::new();
    metadata.insert("tool".to_string(), "rispa".to_string());
    writer.set_metadata("rispa", &metadata).unwrap();
    for k in 0..chunks * PER_CHUNK {
        writer.write_command(k as f64 * 0.05, &command(k)).unwrap();
        if (k + 1) % PER_CHUNK == 0 {
            writer.flush().unwrap();
        }
    }
    if finished {
        writer.finish().unwrap()
    } else {
        let partial = writer.temporary_path().unwrap().to_path_buf();
        std::mem::forget(writer);
        partial
    }
}

/// Offset and total size (head included) of each top-level chunk record.
fn chunk_spans(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let length = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == 0x06 {
            spans.push((at, 9 + length));
        }
        if bytes[at] == 0x02 {
            break;
        }
        at += 9 + length;
    }
    spans
}

/// The message indices a recovered file holds, each checked against the
/// original message it names.
fn restored(path: &Path) -> Result<Vec<usize>, TestCaseError> {
    let recording = rispa::mcap::read(path).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let mut out = Vec::new();
    for m in &recording.command {
        let k = m.data.pressure_kpa[0] as usize;
        prop_assert_eq!(&m.data, &command(k), "a message that was never written");
        prop_assert_eq!(
            m.timestamp.to_nanos(),
            1_700_000_000_000_000_000 + k as u64 * 50_000_000
        );
        out.push(k);
    }
    Ok(out)
}

/// How a chunk is damaged.
#[derive(Debug, Clone)]
enum Damage {
    /// One byte flipped at this fraction of the chunk.
    Flip(f64, u8),
    /// The record's length replaced.
    Length(u64),
}

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        (0.0..1.0f64, 1..=255u8).prop_map(|(at, mask)| Damage::Flip(at, mask)),
        any::<u64>().prop_map(Damage::Length),
        (0..100_000u64).prop_map(Damage::Length),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Random chunks damaged (the first, which holds the channel records,
    /// included: every later chunk starts with their copies), perhaps a cut
    /// end: every message of every intact chunk is restored, in order, and
    /// nothing else.
    #[test]
    fn every_intact_chunk_survives_random_damage(
        chunks in 3usize..7,
        finished in any::<bool>(),
        damaged in proptest::collection::btree_map(0usize..7, damage(), 0..4),
        cut in proptest::option::of(0.0..1.0f64),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let source = recording(&dir.path().join("run.mcap"), chunks, finished);
        let mut bytes = std::fs::read(&source).unwrap();
        let spans = chunk_spans(&bytes);
        // The first chunk holds the channel and no message; then one per flush.
        prop_assert_eq!(spans.len(), chunks + 1);
        let mut bad = BTreeSet::new();
        for (&index, how) in damaged.iter().filter(|(i, _)| **i < spans.len()) {
            let (at, size) = spans[index];
            match how {
                Damage::Flip(fraction, mask) => {
                    let offset = at + ((size as f64 * fraction) as usize).min(size - 1);
                    bytes[offset] ^= mask;
                }
                Damage::Length(length) => {
                    bytes[at + 1..at + 9].copy_from_slice(&length.to_le_bytes());
                }
            }
            bad.insert(index);
        }
        let mut end = bytes.len();
        if let Some(fraction) = cut {
            // Cut inside one of the message chunks.
            let index = 1 + ((chunks as f64 * fraction) as usize).min(chunks - 1);
            let (at, size) = spans[index];
            end = at + 1 + ((size - 1) as f64 * fraction) as usize;
            bytes.truncate(end);
        }
        std::fs::write(&source, &bytes).unwrap();
        let intact: Vec<usize> = (1..spans.len())
            .filter(|i| !bad.contains(i) && spans[*i].0 + spans[*i].1 <= end)
            .flat_map(|i| (i - 1) * PER_CHUNK..i * PER_CHUNK)
            .collect();
        let fixed = dir.path().join("fixed.mcap");
        match recover(&source, &fixed) {
            Ok(report) => {
                let kept = restored(&fixed)?;
                prop_assert!(kept.windows(2).all(|w| w[0] < w[1]), "out of order or doubled: {:?}", kept);
                let kept: BTreeSet<usize> = kept.into_iter().collect();
                for k in &intact {
                    prop_assert!(kept.contains(k), "message {} of an intact chunk lost; report {:?}", k, report);
                }
                prop_assert_eq!(report.messages as usize, kept.len());
                if bad.is_empty() {
                    prop_assert!(report.skipped.is_empty(), "{:?}", report.skipped);
                }
            }
            Err(e) => {
                let text = e.to_string();
                prop_assert!(intact.is_empty(), "refused with intact chunks: {}", text);
                prop_assert!(!text.contains('\n'), "{}", text);
                prop_assert!(!fixed.exists());
            }
        }
    }
}

/// The cases of the issue: a flipped byte in chunk 3 of 4, a corrupted
/// length in chunk 2 of 4; the skipped stretch is said in seconds.
#[test]
fn the_issues_files_keep_their_intact_chunks() {
    for (chunk, length) in [(3usize, false), (2, true)] {
        let dir = tempfile::tempdir().unwrap();
        let source = recording(&dir.path().join("run.mcap"), 4, false);
        let mut bytes = std::fs::read(&source).unwrap();
        let (at, size) = chunk_spans(&bytes)[chunk];
        if length {
            bytes[at + 1..at + 9].copy_from_slice(&(size as u64 * 7).to_le_bytes());
        } else {
            bytes[at + size - 10] ^= 0x40;
        }
        std::fs::write(&source, &bytes).unwrap();
        let fixed = dir.path().join("run.mcap");
        let report = recover(&source, &fixed).unwrap();
        let kept = restored(&fixed).unwrap();
        let expected: Vec<usize> = (0..4 * PER_CHUNK)
            .filter(|k| k / PER_CHUNK != chunk - 1)
            .collect();
        assert_eq!(kept, expected, "{report:?}");
        assert_eq!(report.skipped.len(), 1, "{report:?}");
        let gap = &report.skipped[0];
        let last_before = ((chunk - 1) * PER_CHUNK) as f64 * 0.05 - 0.05;
        assert!(
            (gap.after_secs.unwrap() - last_before).abs() < 1e-9,
            "{gap:?}"
        );
        assert!(
            (gap.before_secs.unwrap() - (chunk * PER_CHUNK) as f64 * 0.05).abs() < 1e-9,
            "{gap:?}"
        );
        // The damaged leftover is kept under a name that says so.
        assert_eq!(
            report.kept_broken,
            Some(dir.path().join("run.mcap.damaged"))
        );
        assert!(!source.exists());
    }
}

/// The first chunk of a partial (the only one holding the channel records
/// as the `mcap` crate writes them) damaged: the copies at the start of
/// every later chunk keep all their messages. A file of another writer,
/// without the copies, is refused in one line instead.
#[test]
fn a_damaged_first_chunk_loses_only_its_own_messages() {
    let dir = tempfile::tempdir().unwrap();
    let source = dir.path().join("run.mcap.partial");
    let mut writer = TrajectoryWriter::create(dir.path().join("run.mcap"), START_NS).unwrap();
    for k in 0..4 * PER_CHUNK {
        writer.write_command(k as f64 * 0.05, &command(k)).unwrap();
        if (k + 1) % PER_CHUNK == 0 {
            writer.flush().unwrap();
        }
    }
    assert_eq!(writer.temporary_path(), Some(source.as_path()));
    std::mem::forget(writer);
    let mut bytes = std::fs::read(&source).unwrap();
    let spans = chunk_spans(&bytes);
    assert_eq!(spans.len(), 4);
    let (at, size) = spans[0];
    bytes[at + size - 10] ^= 0x40;
    std::fs::write(&source, &bytes).unwrap();
    let fixed = dir.path().join("fixed.mcap");
    let report = recover(&source, &fixed).unwrap();
    assert_eq!(
        restored(&fixed).unwrap(),
        (PER_CHUNK..4 * PER_CHUNK).collect::<Vec<_>>()
    );
    assert_eq!(
        (report.dropped_messages, report.skipped.len()),
        (0, 1),
        "{report:?}"
    );

    // The same recording written by the `mcap` crate alone.
    let foreign = dir.path().join("foreign.mcap");
    let mut mcap =
        rispa::mcap::mcap::Writer::new(std::fs::File::create(&foreign).unwrap()).unwrap();
    let channel = mcap
        .add_channel(0, "/rispa/command", "json", &Default::default())
        .unwrap();
    for k in 0..4 * PER_CHUNK {
        let header = rispa::mcap::mcap::records::MessageHeader {
            channel_id: channel,
            sequence: k as u32,
            log_time: START_NS + k as u64 * 50_000_000,
            publish_time: START_NS + k as u64 * 50_000_000,
        };
        mcap.write_to_known_channel(&header, b"{}").unwrap();
        if (k + 1) % PER_CHUNK == 0 {
            mcap.flush().unwrap();
        }
    }
    drop(mcap);
    let mut bytes = std::fs::read(&foreign).unwrap();
    let (at, size) = chunk_spans(&bytes)[0];
    bytes[at + size - 10] ^= 0x40;
    // Cut before the summary, as a kill leaves it.
    bytes.truncate(chunk_spans(&bytes)[3].0 + chunk_spans(&bytes)[3].1);
    std::fs::write(&foreign, &bytes).unwrap();
    let out = dir.path().join("foreign-fixed.mcap");
    let err = recover(&foreign, &out).unwrap_err().to_string();
    assert!(
        err.contains("lost their channel") && !err.contains('\n'),
        "{err}"
    );
    assert!(!out.exists());
}

/// An MCAP file of `chunks` chunks that each claim `claimed_bytes` of
/// uncompressed records from a few bytes of zstd.
fn bomb(chunks: usize, claimed_bytes: u64) -> Vec<u8> {
    let mut out = rispa::mcap::mcap::MAGIC.to_vec();
    // A header: empty profile and library.
    out.push(0x01);
    out.extend(8u64.to_le_bytes());
    out.extend([0u8; 8]);
    // A few bytes standing for zstd data: never decompressed, the claim is refused first.
    let frame: Vec<u8> = vec![0x28, 0xB5, 0x2F, 0xFD, 0x20, 0x00, 0x01, 0x00, 0x00];
    for _ in 0..chunks {
        let mut body = Vec::new();
        body.extend(0u64.to_le_bytes());
        body.extend(0u64.to_le_bytes());
        body.extend(claimed_bytes.to_le_bytes());
        body.extend(0u32.to_le_bytes());
        body.extend(4u32.to_le_bytes());
        body.extend(b"zstd");
        body.extend((frame.len() as u64).to_le_bytes());
        body.extend(&frame);
        out.push(0x06);
        out.extend((body.len() as u64).to_le_bytes());
        out.extend(body);
    }
    out
}

#[test]
fn a_decompression_bomb_is_refused_at_once_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bomb.mcap");
    std::fs::write(&path, bomb(4, 1 << 30)).unwrap();
    let err = rispa::mcap::read(&path).unwrap_err().to_string();
    assert!(
        err.contains("decompress") && err.contains("1024") && !err.contains('\n'),
        "{err}"
    );
    let err = recover(&path, &dir.path().join("out.mcap"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("nothing to recover") && err.contains("1.0 GiB"),
        "{err}"
    );
    assert!(!err.contains('\n'), "{err}");
    assert!(!dir.path().join("out.mcap").exists());
    // Many chunks that each stay under the cap, together far beyond the file.
    std::fs::write(&path, bomb(64, 60 << 20)).unwrap();
    let err = rispa::mcap::read(&path).unwrap_err().to_string();
    assert!(err.contains("in all"), "{err}");
}

#[test]
fn a_png_beyond_the_cap_is_refused_before_anything_is_drawn() {
    use rispa::figures::{PlotOptions, PlotRequest, MAX_PNG_PIXELS};
    let dir = tempfile::tempdir().unwrap();
    let output = dir.path().join("huge.png");
    let request = PlotRequest {
        inputs: vec![dir.path().join("missing.mcap")],
        output: output.clone(),
        kind: None,
        options: PlotOptions {
            width_px: Some(6000),
            height_px: Some(6000),
            png_scale: 8.0,
            ..PlotOptions::default()
        },
    };
    let err = request.run().unwrap_err().to_string();
    assert!(
        err.contains("48000 x 48000") && err.contains("64 megapixels"),
        "{err}"
    );
    assert!(!err.contains('\n') && !output.exists());
    assert_eq!(MAX_PNG_PIXELS, 64 * 1024 * 1024);
}
