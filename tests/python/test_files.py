"""Trajectory files written from Python, read by the foreign `mcap` package and by rispa."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest

import rispa
from support import SAMPLE_TOPICS, TRAJECTORY_TOPICS, foxglove_scene_update_schema, schema_shape

START_NS = 1_700_000_000_123_456_789


def validator(schema_text: bytes) -> jsonschema.protocols.Validator:
    schema = json.loads(schema_text)
    cls = jsonschema.validators.validator_for(schema, default=jsonschema.Draft202012Validator)
    cls.check_schema(schema)
    return cls(schema)


def test_topics_schemas_and_encodings(sym80_file: Path, foreign) -> None:
    content = foreign(sym80_file)
    messages = content["messages"]
    topics = {m["topic"]: m["schema_name"] for m in messages}
    assert topics == TRAJECTORY_TOPICS
    for message in messages:
        assert message["schema_encoding"] == "jsonschema"
        assert message["message_encoding"] == "json"
    counts = {topic: sum(m["topic"] == topic for m in messages) for topic in topics}
    for topic in SAMPLE_TOPICS:
        assert counts[topic] == 201, topic
    assert counts["/rispa/log"] >= 2
    summary = content["summary"]
    assert summary is not None
    assert summary.statistics.message_count == len(messages)
    assert summary.chunk_indexes, "the file is chunked and indexed"
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}


def test_timestamps_and_log_times(sym80_file: Path, foreign) -> None:
    messages = foreign(sym80_file)["messages"]
    log_times = [m["log_time"] for m in messages]
    assert all(a <= b for a, b in zip(log_times, log_times[1:])), "log_time must not decrease in file order"
    for message in messages:
        assert message["publish_time"] == message["log_time"]
        data = message["data"]
        # A SceneUpdate has no timestamp of its own: each entity carries one.
        stamps = [e["timestamp"] for e in data["entities"]] if message["topic"] == "/rispa/scene" else [data["timestamp"]]
        assert stamps
        for stamp in stamps:
            assert set(stamp) == {"sec", "nsec"}
            assert 0 <= stamp["nsec"] < 1_000_000_000
            assert stamp["sec"] * 1_000_000_000 + stamp["nsec"] == message["log_time"]
    assert min(log_times) == START_NS
    state_times = [m["log_time"] for m in messages if m["topic"] == "/rispa/state"]
    np.testing.assert_allclose((np.array(state_times) - START_NS) / 1e9, np.arange(201) / 20.0, atol=1e-9)


def test_messages_validate_against_their_registered_schemas(sym80_file: Path, foreign) -> None:
    messages = foreign(sym80_file)["messages"]
    validators = {}
    for message in messages:
        topic = message["topic"]
        if topic not in validators:
            validators[topic] = validator(message["schema_data"])
        errors = list(validators[topic].iter_errors(message["data"]))
        assert not errors, (topic, [e.message for e in errors[:3]])


def test_scene_is_foxgloves_scene_update(sym80_file: Path, foreign) -> None:
    scenes = [m for m in foreign(sym80_file)["messages"] if m["topic"] == "/rispa/scene"]
    assert len(scenes) == 201
    published = foxglove_scene_update_schema()
    jsonschema.Draft202012Validator.check_schema(published)
    foxglove = jsonschema.Draft202012Validator(published)
    registered = validator(scenes[0]["schema_data"])
    # The registered schema is Foxglove's: same objects, properties, types and bounds.
    assert schema_shape(json.loads(scenes[0]["schema_data"])) == schema_shape(published)
    for scene in scenes:
        data = scene["data"]
        for check in (foxglove, registered):
            errors = list(check.iter_errors(data))
            assert not errors, [e.message for e in errors[:3]]
        assert data["entities"], "every update draws the ring"
        for entity in data["entities"]:
            assert entity["frame_id"]
            assert entity["timestamp"] == data["entities"][0]["timestamp"]


def test_scene_draws_the_ring_contracting(sym80_file: Path, foreign, steps) -> None:
    # The tips of the SPAs, wherever the scene puts them, move inward as the
    # occlusion grows: the scene's extent shrinks from the first to the last update.
    scenes = [m["data"] for m in foreign(sym80_file)["messages"] if m["topic"] == "/rispa/scene"]

    def points(scene) -> np.ndarray:
        found = []
        for entity in scene["entities"]:
            for kind in ("spheres", "cubes", "cylinders", "arrows", "models", "texts"):
                for primitive in entity[kind]:
                    p = primitive["pose"]["position"]
                    found.append((p["x"], p["y"]))
            for kind in ("lines", "triangles"):
                for primitive in entity[kind]:
                    found.extend((p["x"], p["y"]) for p in primitive["points"])
        return np.array(found)

    first, last = points(scenes[0]), points(scenes[-1])
    assert first.shape == last.shape and first.size > 0
    assert not np.allclose(first, last), "the scene moves with the state"


def test_values_metadata_and_attachments(sym80_file: Path, foreign, steps) -> None:
    content = foreign(sym80_file)
    run = steps[0.8]
    by_topic: dict[str, list] = {}
    for message in content["messages"]:
        by_topic.setdefault(message["topic"], []).append(message["data"])
    state = by_topic["/rispa/state"]
    np.testing.assert_allclose([m["occlusion"] for m in state], run.occlusion, rtol=1e-12)
    np.testing.assert_allclose([m["displacement_mm"] for m in state], run.displacement_mm, rtol=1e-12)
    np.testing.assert_allclose([m["velocity_mm_s"] for m in state], run.velocity_mm_s, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose([m["pressure_kpa"] for m in state], run.pressure_kpa, rtol=1e-12)
    command = by_topic["/rispa/command"]
    np.testing.assert_allclose([m["pressure_kpa"] for m in command], run.pressure_kpa, rtol=1e-12)
    reference = by_topic["/rispa/reference"]
    np.testing.assert_allclose([m["occlusion"] for m in reference], run.reference_occlusion)
    logs = by_topic["/rispa/log"]
    assert logs[0]["name"].startswith("rispa.") and "start" in logs[0]["message"]

    meta = content["metadata"]["rispa"]
    assert meta["tool_version"] == rispa.__version__
    assert int(meta["start_time_ns"]) == START_NS
    assert int(meta["seed"]) == 0
    assert json.loads(meta["scenario"]) == {"kind": "symmetric", "occlusion": 0.8}
    model = json.loads(meta["model_parameters"])
    assert model["geometry"]["n_spas"] == 5
    controller = json.loads(meta["controller"])
    k, _, _ = rispa.Ring().lqr()
    np.testing.assert_allclose(controller["gain"], k, rtol=1e-12)
    assert "config.json" in content["attachments"]
    config = json.loads(content["attachments"]["config.json"])
    assert config["scenario"]["kind"] == "symmetric"


def test_rispa_reads_its_own_files(sym80_file: Path, steps) -> None:
    run = steps[0.8]
    rec = rispa.read(sym80_file)
    assert rec.n_spas == 5
    assert rec.start_time_ns == START_NS
    assert rec.duration_secs == pytest.approx(10.0)
    assert rec.topic_counts["/rispa/state"] == 201
    assert rec.scene_count == 201
    state = rec.state
    np.testing.assert_allclose(state["time_secs"], run.time_secs, atol=1e-9)
    assert state["timestamp_ns"].dtype == np.uint64
    assert state["timestamp_ns"][0] == START_NS
    np.testing.assert_allclose(state["occlusion"], run.occlusion, rtol=1e-12)
    np.testing.assert_allclose(rec.command["pressure_kpa"], run.pressure_kpa, rtol=1e-12)
    np.testing.assert_allclose(rec.reference["displacement_mm"], run.reference_displacement_mm, rtol=1e-12)
    np.testing.assert_array_equal(state["clamped"], run.clamped)
    assert "repeat" not in state  # generated files have no repeats
    assert rec.sensors["counts"].shape[0] == 0
    assert rec.metadata["rispa"]["tool"] == "rispa"
    assert [e["kind"] for e in rec.events] == [e["kind"] for e in run.events]
    back = rec.to_trajectory()
    np.testing.assert_allclose(back.occlusion, run.occlusion, rtol=1e-12)
    np.testing.assert_allclose(back.velocity_mm_s, run.velocity_mm_s, rtol=1e-12, atol=1e-12)


def test_write_trajectory_from_arrays(tmp_path: Path, foreign) -> None:
    n_samples, n = 41, 5
    times = np.arange(n_samples) / 20.0
    reference = np.tile(np.linspace(0.3, 0.7, n), (n_samples, 1))
    ring = rispa.Ring()
    pressure = np.tile(ring.hold_pressure_kpa(reference[0]), (n_samples, 1))
    path = rispa.write_trajectory(tmp_path / "arrays.mcap", times, reference, pressure, start_time_ns=START_NS)
    assert Path(path).is_file()
    content = foreign(path)
    assert {m["topic"] for m in content["messages"]} == set(TRAJECTORY_TOPICS)
    commands = [m["data"]["pressure_kpa"] for m in content["messages"] if m["topic"] == "/rispa/command"]
    np.testing.assert_allclose(commands, pressure, rtol=1e-12)
    rec = rispa.read(path)
    # No state given: the model's open-loop response, which stays at rest on
    # the first reference under its holding pressure.
    np.testing.assert_allclose(rec.state["occlusion"], reference, atol=1e-9)
    np.testing.assert_allclose(rec.state["velocity_mm_s"], 0, atol=1e-6)

    # With the state given, it is written as given.
    occlusion = reference + 0.01 * np.sin(times)[:, None]
    traj = rispa.Trajectory.from_arrays(times, reference, pressure, occlusion=occlusion, rate_hz=20)
    np.testing.assert_allclose(traj.displacement_mm, occlusion * 25.0)
    written = rispa.write(tmp_path / "given.mcap", traj, metadata={"operator": "pytest", "run": 3})
    rec = rispa.read(written)
    np.testing.assert_allclose(rec.state["occlusion"], occlusion, rtol=1e-12)
    assert rec.metadata["rispa"]["operator"] == "pytest"
    assert rec.metadata["rispa"]["run"] == "3"


def test_open_loop_state_follows_the_model(tmp_path: Path) -> None:
    # A pressure step from rest: the written state approaches the static map.
    times = np.arange(0, 8.0001, 0.05)
    reference = np.full((len(times), 5), 0.46)  # rest at 0 kPa
    pressure = np.full((len(times), 5), 50.0)
    traj = rispa.Trajectory.from_arrays(times, reference, pressure)
    final = rispa.Ring().static_occlusion(50.0)
    np.testing.assert_allclose(traj.occlusion[0], 0.46, atol=1e-3)
    np.testing.assert_allclose(traj.occlusion[-1], final, atol=2e-3)
    assert np.all(np.diff(traj.occlusion[:, 0]) >= -1e-12), "a first-order-like rise, no overshoot"


def test_reads_a_rig_recording_written_by_a_foreign_writer(tmp_path: Path) -> None:
    """A recording as a rig makes it (repeats, sensors, ground truth, a foreign
    topic), written with the `mcap` package's own writer, read by rispa."""
    from mcap.writer import Writer

    n, per_repeat, start = 3, 4, 1_800_000_000_000_000_000
    path = tmp_path / "rig.mcap"
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start()
        channels = {}
        for topic, schema_name in [
            ("/rispa/reference", "rispa.Reference"),
            ("/rispa/command", "rispa.Command"),
            ("/rispa/sensors", "rispa.Sensors"),
            ("/rispa/truth", "rispa.State"),
            ("/lab/notes", "lab.Note"),
        ]:
            schema_id = writer.register_schema(schema_name, "jsonschema", json.dumps({"type": "object"}).encode())
            channels[topic] = writer.register_channel(topic, "json", schema_id)
        writer.add_metadata("rispa", {"start_time_ns": str(start), "tool": "rig"})
        for repeat in range(2):
            for k in range(per_repeat):
                t = start + (repeat * per_repeat + k) * 50_000_000
                stamp = {"sec": t // 1_000_000_000, "nsec": t % 1_000_000_000}
                bodies = {
                    "/rispa/reference": {"occlusion": [0.5] * n, "displacement_mm": [12.5] * n},
                    "/rispa/command": {"pressure_kpa": [10.0 * k] * n},
                    "/rispa/sensors": {
                        "counts": [1000 + k, 2000, 3000],
                        "occlusion": [0.1 * k] * n,
                        "pressure_kpa": [9.5 * k] * n,
                        **({"valid": [True, k != 2, True]} if repeat == 1 else {}),
                    },
                    "/rispa/truth": {
                        "occlusion": [0.4] * n,
                        "displacement_mm": [10.0] * n,
                        "velocity_mm_s": [0.0] * n,
                        "pressure_kpa": [10.0 * k] * n,
                        "clamped": [False] * n,
                    },
                }
                for topic, body in bodies.items():
                    message = {"timestamp": stamp, **body, "repeat": repeat}
                    writer.add_message(channels[topic], log_time=t, data=json.dumps(message).encode(), publish_time=t)
                if k == 0:
                    writer.add_message(channels["/lab/notes"], log_time=t, data=b'{"text": "hi"}', publish_time=t)
        writer.finish()

    rec = rispa.read(path)
    assert rec.n_spas == n
    assert rec.repeats == [0, 1]
    assert rec.start_time_ns == start
    assert rec.topic_counts["/lab/notes"] == 2
    command = rec.command
    assert command["pressure_kpa"].shape == (2 * per_repeat, n)
    np.testing.assert_array_equal(command["repeat"], [0] * per_repeat + [1] * per_repeat)
    np.testing.assert_allclose(command["time_secs"], np.arange(2 * per_repeat) * 0.05)
    sensors = rec.sensors
    assert sensors["counts"].dtype == np.uint32
    np.testing.assert_array_equal(sensors["counts"][:per_repeat, 0], 1000 + np.arange(per_repeat))
    # `valid` absent means valid; one dropout in repeat 1, sample 2, sensor 1.
    assert sensors["valid"].sum() == sensors["valid"].size - 1
    assert not sensors["valid"][per_repeat + 2, 1]
    np.testing.assert_allclose(rec.truth["occlusion"], 0.4)
    assert rec.state["occlusion"].shape == (0, n)
    # A rig recording has no state to pair with the commands: not a trajectory.
    with pytest.raises(rispa.InvalidFileError):
        rec.to_trajectory()
