"""Helpers of the Python suite that do not depend on rispa: constants, a
foreign MCAP reader, an independent settling-time measure and Foxglove's
published SceneUpdate JSON schema (transcribed)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

#: The repository's root.
ROOT = Path(__file__).resolve().parents[2]

#: The paper's symmetric steps (occlusion ratios).
PAPER_STEPS = (0.4, 0.6, 0.8)
#: The paper's full-closure experiment: one SPA to the centre, four to 80 %.
FULL_CLOSURE = (1.0, 0.8, 0.8, 0.8, 0.8)
#: Topics every generated trajectory file holds.
TRAJECTORY_TOPICS = {
    "/rispa/reference": "rispa.Reference",
    "/rispa/command": "rispa.Command",
    "/rispa/state": "rispa.State",
    "/rispa/scene": "foxglove.SceneUpdate",
    "/rispa/log": "foxglove.Log",
}
#: Topics with one message per sample.
SAMPLE_TOPICS = ("/rispa/reference", "/rispa/command", "/rispa/state", "/rispa/scene")


def read_foreign(path: Path) -> dict[str, Any]:
    """Everything in an MCAP file, read with the foreign ``mcap`` package.

    Returns a dict with ``messages`` (file order: topic, schema name, schema
    encoding, schema text, message encoding, log time, publish time, decoded
    JSON), ``metadata`` (name → dict), ``attachments`` (name → bytes) and
    ``summary`` (the ``mcap`` Summary, or None).
    """
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        messages = []
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            messages.append(
                {
                    "topic": channel.topic,
                    "schema_name": schema.name if schema else None,
                    "schema_encoding": schema.encoding if schema else None,
                    "schema_data": bytes(schema.data) if schema else b"",
                    "message_encoding": channel.message_encoding,
                    "log_time": message.log_time,
                    "publish_time": message.publish_time,
                    "data": json.loads(message.data),
                }
            )
        metadata = {record.name: dict(record.metadata) for record in reader.iter_metadata()}
        attachments = {a.name: bytes(a.data) for a in reader.iter_attachments()}
    return {
        "messages": messages,
        "metadata": metadata,
        "attachments": attachments,
        "summary": summary,
    }



def settling_time_secs(times: np.ndarray, values: np.ndarray, target: float, band: float = 0.02) -> float:
    """2 % settling time of a step from t = times[0], computed independently of rispa.

    The band is ``band`` times the step size ``|target - values[0]|``; the
    settling time is the first sample after the last one outside the band.
    """
    tolerance = band * abs(target - values[0])
    outside = np.flatnonzero(np.abs(values - target) > tolerance)
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    assert last + 1 < len(values), "the signal ends outside the band"
    return float(times[last + 1] - times[0])


# --- Foxglove's published foxglove.SceneUpdate JSON schema ------------------
#
# Transcribed from the schema Foxglove publishes in foxglove-sdk
# (schemas/jsonschema/SceneUpdate.json): every object type with its
# properties, JSON types, bounds, enumerations and `required` lists. The
# optional provenance fields (`message_id`, `lineage`) and the descriptions
# are left out. Built here, independently of rispa's own copy, so that a
# scene message that validates against it is a Foxglove scene message.


def _obj(title: str | None, properties: dict[str, Any], required: bool = True) -> dict[str, Any]:
    schema: dict[str, Any] = {"type": "object", "properties": properties}
    if title is not None:
        schema["title"] = title
    if required:
        schema["required"] = list(properties)
    return schema


def _num() -> dict[str, Any]:
    return {"type": "number"}


def _array(items: dict[str, Any]) -> dict[str, Any]:
    return {"type": "array", "items": items}


def _time() -> dict[str, Any]:
    schema = _obj(
        "time",
        {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        required=False,
    )
    return schema


def _duration() -> dict[str, Any]:
    return _obj(
        "duration",
        {"sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}},
        required=False,
    )


def _enum(title: str, cases: list[tuple[str, int]]) -> dict[str, Any]:
    return {"title": title, "oneOf": [{"title": name, "const": value} for name, value in cases]}


def _vector3() -> dict[str, Any]:
    return _obj("foxglove.Vector3", {"x": _num(), "y": _num(), "z": _num()})


def _point3() -> dict[str, Any]:
    return _obj("foxglove.Point3", {"x": _num(), "y": _num(), "z": _num()})


def _pose() -> dict[str, Any]:
    quaternion = _obj("foxglove.Quaternion", {"x": _num(), "y": _num(), "z": _num(), "w": _num()})
    return _obj("foxglove.Pose", {"position": _vector3(), "orientation": quaternion})


def _color() -> dict[str, Any]:
    return _obj("foxglove.Color", {"r": _num(), "g": _num(), "b": _num(), "a": _num()})


def _indices() -> dict[str, Any]:
    return _array({"type": "integer", "minimum": 0})


def foxglove_scene_update_schema() -> dict[str, Any]:
    """Foxglove's ``foxglove.SceneUpdate`` JSON schema (draft 2020-12 compatible)."""
    boolean = {"type": "boolean"}
    string = {"type": "string"}
    primitives = {
        "arrows": _obj(
            "foxglove.ArrowPrimitive",
            {
                "pose": _pose(),
                "shaft_length": _num(),
                "shaft_diameter": _num(),
                "head_length": _num(),
                "head_diameter": _num(),
                "color": _color(),
            },
        ),
        "cubes": _obj("foxglove.CubePrimitive", {"pose": _pose(), "size": _vector3(), "color": _color()}),
        "spheres": _obj("foxglove.SpherePrimitive", {"pose": _pose(), "size": _vector3(), "color": _color()}),
        "cylinders": _obj(
            "foxglove.CylinderPrimitive",
            {
                "pose": _pose(),
                "size": _vector3(),
                "bottom_scale": _num(),
                "top_scale": _num(),
                "color": _color(),
            },
        ),
        "lines": _obj(
            "foxglove.LinePrimitive",
            {
                "type": _enum("foxglove.LineType", [("LINE_STRIP", 0), ("LINE_LOOP", 1), ("LINE_LIST", 2)]),
                "pose": _pose(),
                "thickness": _num(),
                "scale_invariant": boolean,
                "points": _array(_point3()),
                "color": _color(),
                "colors": _array(_color()),
                "indices": _indices(),
            },
        ),
        "triangles": _obj(
            "foxglove.TriangleListPrimitive",
            {
                "pose": _pose(),
                "points": _array(_point3()),
                "color": _color(),
                "colors": _array(_color()),
                "indices": _indices(),
            },
        ),
        "texts": _obj(
            "foxglove.TextPrimitive",
            {
                "pose": _pose(),
                "billboard": boolean,
                "font_size": _num(),
                "scale_invariant": boolean,
                "color": _color(),
                "text": string,
            },
        ),
        "models": _obj(
            "foxglove.ModelPrimitive",
            {
                "pose": _pose(),
                "scale": _vector3(),
                "color": _color(),
                "override_color": boolean,
                "url": string,
                "media_type": string,
                "data": {"type": "string", "contentEncoding": "base64"},
            },
        ),
    }
    entity_properties: dict[str, Any] = {
        "timestamp": _time(),
        "frame_id": string,
        "id": string,
        "lifetime": _duration(),
        "frame_locked": boolean,
        "metadata": _array(_obj("foxglove.KeyValuePair", {"key": string, "value": string})),
    }
    entity_properties.update({name: _array(item) for name, item in primitives.items()})
    deletion = _obj(
        "foxglove.SceneEntityDeletion",
        {
            "timestamp": _time(),
            "type": _enum("foxglove.SceneEntityDeletionType", [("MATCHING_ID", 0), ("ALL", 1)]),
            "id": string,
        },
    )
    schema = _obj(
        "foxglove.SceneUpdate",
        {"deletions": _array(deletion), "entities": _array(_obj("foxglove.SceneEntity", entity_properties))},
    )
    return schema


def schema_shape(schema: Any) -> Any:
    """A schema without its descriptions, comments, ``$schema`` and ``required``
    lists: what two transcriptions of one schema must share."""
    if isinstance(schema, dict):
        return {
            key: schema_shape(value)
            for key, value in schema.items()
            if key not in {"description", "$comment", "$schema", "required"}
        }
    if isinstance(schema, list):
        return [schema_shape(item) for item in schema]
    return schema


def rispa_cli() -> Path:
    """The `rispa` binary: $RISPA_CLI (required to exist when set), else the workspace's build."""
    chosen = os.environ.get("RISPA_CLI")
    if chosen:
        assert Path(chosen).is_file(), f"RISPA_CLI={chosen} does not exist"
        return Path(chosen).resolve()
    for build in ("debug", "release"):
        binary = ROOT / "target" / build / "rispa"
        if binary.is_file():
            return binary
    pytest.skip("no rispa binary built (cargo build -p rispa-cli, or set RISPA_CLI)")


#: The commands that write a file for a long while (TRAJECTORY stands for a
#: trajectory path), for the tests of a full disk and a file-size limit.
WRITING_COMMANDS = [
    ["generate", "symmetric", "--spas", "200", "--occlusion", "0.3", "--allow-overlap"],
    ["replay", "TRAJECTORY", "--rig", "mock", "--speed", "max", "--repeats", "3"],
    ["calibrate", "--rig", "mock", "--speed", "max"],
]
WRITING_COMMAND_IDS = ["generate", "replay", "calibrate"]
