"""The two front ends over one library: the same request writes the same file,
the defaults come from one table, results are objects, files are bytes too."""

from __future__ import annotations

import ast
import importlib.resources
import inspect
import io
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import rispa
from rispa import _rispa
from support import ROOT, rispa_cli


#: The step of the table whose defaults each function's signature shows.
STEPS = {
    "generate_symmetric": "generate",
    "generate_asymmetric": "generate",
    "generate_peristaltic": "generate",
    "generate_custom": "generate",
    "replay": "replay",
    "calibrate": "calibrate",
    "identify": "identify",
    "MockRig": "mock",
    "Ring": "ring",
    "max_spas_that_fit": "ring",
}
#: The unit a signature shows a parameter in, against the table's SI one.
UNITS = {"_kpa": ("_pa", 1e-3), "_mm": ("_m", 1e3)}


def table_default(step: str, name: str) -> Any:
    """The table's default for `step`'s parameter `name`, in that parameter's unit."""
    for edge, (si, scale) in UNITS.items():
        if name.endswith(edge):
            value = rispa.DEFAULTS.get(f"{step}.{name[: -len(edge)]}{si}")
            return None if value is None else value * scale
    return rispa.DEFAULTS.get(f"{step}.{name}")


def stub_defaults() -> dict[str, dict[str, Any]]:
    """Per function of the stubs, the literal defaults of its keyword parameters."""
    tree = ast.parse(importlib.resources.files("rispa").joinpath("_rispa.pyi").read_text())
    out: dict[str, dict[str, Any]] = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            args = node.args
            pairs = list(zip(args.args[len(args.args) - len(args.defaults) :], args.defaults))
            pairs += [(a, d) for a, d in zip(args.kwonlyargs, args.kw_defaults) if d is not None]
            out[node.name] = {a.arg: ast.literal_eval(d) for a, d in pairs if isinstance(d, ast.Constant)}
    return out


def test_signatures_and_stubs_show_the_table_defaults() -> None:
    stubs = stub_defaults()
    checked = 0
    for name, step in STEPS.items():
        function = getattr(_rispa, name)
        runtime = inspect.signature(function)
        for parameter in runtime.parameters.values():
            expected = table_default(step, parameter.name)
            if expected is None or parameter.default is inspect.Parameter.empty or parameter.default is None:
                continue
            assert parameter.default == pytest.approx(expected), f"{name}({parameter.name}=...)"
            stub = stubs.get(name, {}).get(parameter.name)
            assert stub is None or stub == pytest.approx(expected), f"stub {name}({parameter.name}={stub})"
            checked += 1
    # rate_hz of four generators, seed, frequency, cycles, baseline, tip width, radius...
    assert checked >= 12, checked
    assert rispa.DEFAULTS["valve.min_pa"] == -80e3 and rispa.DEFAULTS["valve.max_pa"] == 140e3
    assert all(key.count(".") == 1 for key in rispa.DEFAULTS), "keys are step.parameter"


def test_the_stubs_carry_the_compiled_docstrings() -> None:
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "sync_stub_docs.py"), "--check"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_results_are_frozen_objects_with_their_json_form(tmp_path: Path) -> None:
    trajectory = rispa.generate_symmetric(0.6, duration_secs=2).write(tmp_path / "t.mcap")
    report = rispa.replay(trajectory, tmp_path / "r.mcap", repeats=2, seed=1)
    assert isinstance(report, rispa.ReplayResult)
    assert report.status == "completed" and report.repeats_completed == 2
    assert isinstance(report.jitter, rispa.JitterStats) and report.faults == ()
    with pytest.raises(AttributeError):
        report.status = "faulted"  # type: ignore[misc]
    table = rispa.analyze(report.path)
    assert isinstance(table.rows[0], rispa.SpaRow)
    assert isinstance(table.rows[0].measured, rispa.SignalStats)
    again = rispa.AnalysisResult.from_dict(json.loads(json.dumps(table.to_dict())))
    assert again == table
    assert report.median_abs_error == pytest.approx(table.median_abs_error)
    with pytest.raises(TypeError, match="unknown fields"):
        rispa.JitterStats.from_dict({**report.jitter.to_dict(), "extra": 1})


def test_read_takes_bytes_and_binary_files(tmp_path: Path) -> None:
    run = rispa.generate_symmetric(0.8, duration_secs=1)
    data = run.to_bytes()
    from_bytes = rispa.read(data)
    assert from_bytes.state["occlusion"].shape == (21, 5)
    buffer = io.BytesIO()
    assert run.write(buffer) is None
    from_buffer = rispa.read(io.BytesIO(buffer.getvalue()))
    assert (from_buffer.state["occlusion"] == from_bytes.state["occlusion"]).all()
    with open(run.write(tmp_path / "f.mcap"), "rb") as handle:
        assert rispa.read(handle).command["pressure_kpa"].shape == (21, 5)
    with pytest.raises(rispa.InvalidInputError, match="binary mode"):
        with open(tmp_path / "f.mcap", encoding="latin-1") as text:
            rispa.read(text)


def _without_times(value: Any) -> Any:
    """A message payload without its timestamps (the two files start at different times)."""
    if isinstance(value, dict):
        return {k: _without_times(v) for k, v in value.items() if k not in ("timestamp", "frame_id_timestamp")}
    if isinstance(value, list):
        return [_without_times(v) for v in value]
    return value


def _contents(path: Path) -> tuple[dict, dict, dict]:
    """Messages per topic (payloads without times), metadata, attachments of a file."""
    from mcap.reader import make_reader

    with open(path, "rb") as handle:
        reader = make_reader(handle)
        messages: dict[str, list] = {}
        for _, channel, message in reader.iter_messages():
            messages.setdefault(channel.topic, []).append(_without_times(json.loads(message.data)))
        handle.seek(0)
        metadata = {m.name: dict(m.metadata) for m in make_reader(handle).iter_metadata()}
        handle.seek(0)
        attachments = {a.name: (a.media_type, a.data) for a in make_reader(handle).iter_attachments()}
    return messages, metadata, attachments


def test_the_cli_and_python_write_the_same_file_for_the_same_request(tmp_path: Path) -> None:
    cli_file = tmp_path / "cli.mcap"
    done = subprocess.run(
        [str(rispa_cli()), "generate", "symmetric", "--occlusion", "0.8", "--duration-secs", "2", "--spas", "5", "-o", str(cli_file)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    python_file = rispa.generate_symmetric(0.8, duration_secs=2, spas=5).write(tmp_path / "python.mcap")
    cli, python = _contents(cli_file), _contents(Path(python_file))
    assert cli[0].keys() == python[0].keys() == {"/rispa/reference", "/rispa/command", "/rispa/state", "/rispa/scene", "/rispa/log"}
    for topic in cli[0]:
        assert cli[0][topic] == python[0][topic], topic
    for record in ("rispa", "rispa.ring"):
        a, b = dict(cli[1][record]), dict(python[1][record])
        for key in ("start_time_ns", "interface", "command_line"):
            a.pop(key, None)
            b.pop(key, None)
        assert a == b, record
    assert cli[1]["rispa"]["interface"] == "cli" and python[1]["rispa"]["interface"] == "python"
    assert cli[2] == python[2]


def _same_fields(result_class: type, data: Any, where: str) -> int:
    """Asserts that `data` (a report's JSON form) has exactly the fields of
    `result_class`, recursively through nested result classes; returns how
    many fields were compared."""
    import dataclasses
    import typing

    hints = typing.get_type_hints(result_class)
    names = {f.name for f in dataclasses.fields(result_class)}
    assert set(data) == names, f"{where}: report {sorted(set(data) ^ names)} differ from {result_class.__name__}"
    compared = len(names)
    for name in names:
        hint, value = hints[name], data[name]
        inner = [a for a in typing.get_args(hint) if a is not type(None)] or [hint]
        for candidate in inner:
            args = typing.get_args(candidate)
            if isinstance(candidate, type) and issubclass(candidate, rispa.results._Result) and isinstance(value, dict):
                compared += _same_fields(candidate, value, f"{where}.{name}")
            elif args and isinstance(value, list) and value and isinstance(args[0], type) and issubclass(args[0], rispa.results._Result):
                compared += _same_fields(args[0], value[0], f"{where}.{name}[0]")
    return compared


def test_the_result_classes_hold_every_field_of_the_reports(tmp_path: Path) -> None:
    """Each result class against the report the library serialized, field by field."""
    calibration = _rispa.calibrate(tmp_path / "cal.json", seed=2)
    trajectory = rispa.generate_symmetric(0.6, duration_secs=2).write(tmp_path / "t.mcap")
    replay = _rispa.replay(trajectory, tmp_path / "r.mcap", repeats=2, seed=2, calibration=tmp_path / "cal.json")
    compared = _same_fields(rispa.CalibrationResult, calibration, "calibrate")
    compared += _same_fields(rispa.ReplayResult, replay, "replay")
    compared += _same_fields(rispa.AnalysisResult, _rispa.analyze(tmp_path / "r.mcap"), "analyze")
    compared += _same_fields(rispa.IdentifyResult, _rispa.identify([calibration["staircase_path"]]), "identify")
    assert compared > 60, compared
