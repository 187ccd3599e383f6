"""The package as installed: version, typed front, docs, exception hierarchy."""

from __future__ import annotations

import ast
import json
import importlib.resources
import inspect
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import rispa
from rispa import _rispa

ROOT = Path(__file__).resolve().parents[2]


def test_version_matches_the_workspace() -> None:
    assert re.fullmatch(r"\d+\.\d+\.\d+.*", rispa.__version__)
    cargo = (ROOT / "Cargo.toml").read_text()
    workspace_version = re.search(r'\[workspace\.package\][^\[]*?version\s*=\s*"([^"]+)"', cargo, re.S)
    if workspace_version:
        assert rispa.__version__ == workspace_version.group(1)
    from importlib.metadata import version

    assert version("rispa") == rispa.__version__


def test_typed_front_ships() -> None:
    files = importlib.resources.files("rispa")
    assert files.joinpath("py.typed").is_file()
    assert files.joinpath("_rispa.pyi").is_file()


def test_stub_covers_the_native_module() -> None:
    stub = ast.parse(importlib.resources.files("rispa").joinpath("_rispa.pyi").read_text())
    stubbed = {node.name for node in stub.body if isinstance(node, (ast.FunctionDef, ast.ClassDef))}
    stubbed |= {t.id for node in stub.body if isinstance(node, ast.AnnAssign) for t in [node.target] if isinstance(t, ast.Name)}
    public = {name for name in dir(_rispa) if not name.startswith("_")} | {"__version__"}
    assert public <= stubbed, public - stubbed
    # Stubbed methods exist at runtime.
    for node in stub.body:
        if isinstance(node, ast.ClassDef) and hasattr(_rispa, node.name):
            runtime = getattr(_rispa, node.name)
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and not item.name.startswith("__"):
                    assert hasattr(runtime, item.name), f"{node.name}.{item.name}"


def _is_overload(node: ast.AST) -> bool:
    return any(
        (isinstance(d, ast.Name) and d.id == "overload") or (isinstance(d, ast.Attribute) and d.attr == "overload")
        for d in getattr(node, "decorator_list", [])
    )


def test_stub_defines_each_name_once_with_the_runtime_parameters() -> None:
    # A type checker takes the last of two definitions: a stale copy left by a
    # merge would silently hide the current signatures.
    stub = ast.parse(importlib.resources.files("rispa").joinpath("_rispa.pyi").read_text())
    seen: dict[str, int] = {}
    for node in stub.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and not _is_overload(node):
            assert node.name not in seen, f"{node.name} defined at lines {seen[node.name]} and {node.lineno}"
            seen[node.name] = node.lineno
    # Each module function's stub (every overload together) names the
    # keywords the compiled function takes: a stub keyword the function does
    # not know type-checks and then fails at run time. (A positional-only
    # name, like the system object of care(sys, Q, R), is not a keyword.)
    stubbed: dict[str, set[str]] = {}
    for node in stub.body:
        if isinstance(node, ast.FunctionDef):
            args = node.args
            names = {a.arg for a in args.args + args.kwonlyargs}
            stubbed.setdefault(node.name, set()).update(names)
    for name, names in stubbed.items():
        runtime = getattr(_rispa, name, None)
        if runtime is None or not getattr(runtime, "__text_signature__", None):
            continue
        params = {
            p.name
            for p in inspect.signature(runtime).parameters.values()
            if p.kind is not inspect.Parameter.POSITIONAL_ONLY
        }
        assert names == params, f"{name}: stub {sorted(names)}, compiled {sorted(params)}"


def test_all_is_complete_and_documented() -> None:
    for name in rispa.__all__:
        obj = getattr(rispa, name)
        if callable(obj):
            assert inspect.getdoc(obj), name
    for name in ("generate_symmetric", "care", "lqr", "read", "write_trajectory", "max_spas_that_fit"):
        doc = inspect.getdoc(getattr(rispa, name))
        assert "Parameters" in doc and "Returns" in doc, name
    # Units are named in the docs of the edge functions.
    assert "(kPa)" in inspect.getdoc(rispa.Trajectory.pressure_kpa)
    assert "(s)" in inspect.getdoc(rispa.generate_symmetric)
    assert rispa.RingModel is rispa.Ring


def test_exception_hierarchy() -> None:
    assert issubclass(rispa.InvalidInputError, rispa.RispaError)
    assert issubclass(rispa.InvalidInputError, ValueError)
    assert issubclass(rispa.InvalidFileError, rispa.InvalidInputError)
    assert issubclass(rispa.SolverError, rispa.RispaError)
    assert issubclass(rispa.SolverError, np.linalg.LinAlgError)
    assert issubclass(rispa.FileError, OSError) and issubclass(rispa.FileError, ValueError)
    assert issubclass(rispa.MissingFileError, FileNotFoundError)
    for exc in (rispa.InvalidInputError, rispa.SolverError, rispa.FileError, rispa.MissingFileError):
        assert exc.__module__ == "rispa"
    # They can be raised and caught from Python too.
    with pytest.raises(rispa.RispaError):
        raise rispa.InvalidInputError("spas: bad")


def test_signatures_show_the_defaults() -> None:
    signature = inspect.signature(rispa.generate_symmetric)
    assert signature.parameters["rate_hz"].default == 20.0
    assert signature.parameters["rate_hz"].kind is inspect.Parameter.KEYWORD_ONLY
    assert list(inspect.signature(rispa.care).parameters) == ["A", "B", "Q", "R", "S", "E", "stabilizing", "method"]
    assert list(inspect.signature(rispa.lqr).parameters) == ["A", "B", "Q", "R", "N", "integral_action", "method"]


def cli_candidates() -> list[Path]:
    """CLI binaries to try: $RISPA_CLI, the workspace's builds, then PATH."""
    import os

    candidates = []
    if os.environ.get("RISPA_CLI"):
        candidates.append(Path(os.environ["RISPA_CLI"]))
    candidates += [ROOT / "target" / "release" / "rispa", ROOT / "target" / "debug" / "rispa"]
    found = shutil.which("rispa")
    if found:
        candidates.append(Path(found))
    return [c for c in candidates if c.is_file()]


def test_cli_and_python_write_the_same_trajectory(tmp_path: Path) -> None:
    """The CLI (another crate, with its own tests) and Python simulate alike.

    Skipped unless a working `rispa` binary is found (set RISPA_CLI to choose one)."""
    out = tmp_path / "cli.mcap"
    tried = []
    for binary in cli_candidates():
        done = subprocess.run(
            [str(binary), "generate", "symmetric", "--occlusion", "0.8", "--duration-secs", "2", "-o", str(out)],
            capture_output=True,
            text=True,
        )
        if done.returncode == 0 and out.is_file():
            break
        tried.append(f"{binary} (exit {done.returncode}, no file)")
    else:
        pytest.skip("no working rispa CLI binary: " + ("; ".join(tried) or "none built"))
    from_cli = rispa.read(out)
    from_python = rispa.generate_symmetric(0.8, duration_secs=2)
    np.testing.assert_allclose(from_cli.state["occlusion"], from_python.occlusion, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(from_cli.command["pressure_kpa"], from_python.pressure_kpa, rtol=1e-9, atol=1e-9)
    assert json.loads(from_cli.metadata["rispa"]["scenario"]) == json.loads(
        from_python.metadata["scenario"]
    )
    np.testing.assert_allclose(
        json.loads(from_cli.metadata["rispa"]["controller"])["gain"],
        json.loads(from_python.metadata["controller"])["gain"],
        rtol=1e-12,
    )


@pytest.mark.parametrize("module", [rispa, _rispa], ids=["rispa", "rispa._rispa"])
def test_docstring_examples_run(module, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import doctest

    monkeypatch.chdir(tmp_path)
    finder = doctest.DocTestFinder()
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = [t for t in finder.find(module, module.__name__) if t.examples]
    if module is _rispa:
        # The native module's docstrings carry the examples of the Rust bindings.
        assert len(tests) >= 5, [t.name for t in tests]
    for test in tests:
        runner.run(test)
    assert runner.failures == 0
