"""Copies the native module's docstrings into its type stubs.

IDEs show the docstrings of ``python/rispa/_rispa.pyi``; ``help()`` shows the
ones compiled into ``rispa._rispa`` (written once, in the Rust sources). This
script makes the stubs carry the compiled ones, so the two never drift:

    .venv/bin/python scripts/sync_stub_docs.py          # rewrite the stubs
    .venv/bin/python scripts/sync_stub_docs.py --check  # exit 1 if they differ

``tests/python/test_package.py`` runs the check.
"""

from __future__ import annotations

import argparse
import ast
import inspect
import sys
from pathlib import Path
from typing import Any, Iterator, Optional

STUBS = Path(__file__).resolve().parent.parent / "python" / "rispa" / "_rispa.pyi"


def runtime_doc(module: Any, owner: Optional[str], name: str) -> Optional[str]:
    """The compiled docstring of `name` (in class `owner`, if given).

    A class only the stubs know (a ``Protocol`` that types arguments) has none.
    """
    target = getattr(module, owner, None) if owner else module
    if target is None:
        return None
    member = inspect.getattr_static(target, name, None) if owner else getattr(target, name, None)
    if member is None:
        return None
    if owner and name in ("__init__", "__new__"):
        member = target
    doc = inspect.getdoc(member)
    if not doc or doc.startswith(("Initialize self.", "Return repr(self).", "Create and return a new object.")):
        return None
    return doc


def definitions(tree: ast.Module) -> Iterator[tuple[Optional[str], ast.AST]]:
    """Every function and class of the stubs, with the class it belongs to."""
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            yield None, node
        elif isinstance(node, ast.ClassDef):
            yield None, node
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    yield node.name, item


def quoted(doc: str, indent: str) -> list[str]:
    """`doc` as the lines of a triple-quoted docstring at `indent`."""
    body = doc.replace("\\", "\\\\").replace('"""', '\\"\\"\\"')
    lines = body.splitlines()
    if len(lines) == 1:
        return [f'{indent}"""{lines[0]}"""']
    out = [f'{indent}"""{lines[0]}']
    out += [f"{indent}{line}" if line else "" for line in lines[1:]]
    out.append(f'{indent}"""')
    return out


def synced(text: str, module: Any) -> str:
    """The stubs with every docstring replaced by the compiled one."""
    tree = ast.parse(text)
    lines = text.splitlines()
    edits: list[tuple[int, int, list[str]]] = []
    for owner, node in definitions(tree):
        assert isinstance(node, (ast.FunctionDef, ast.ClassDef))
        name = node.name
        if isinstance(node, ast.ClassDef):
            doc = inspect.getdoc(getattr(module, name, None)) if hasattr(module, name) else None
        else:
            doc = runtime_doc(module, owner, name)
        if not doc:
            continue
        first = node.body[0]
        value = getattr(first, "value", None)
        replaceable = isinstance(first, ast.Expr) and isinstance(value, ast.Constant) and (
            isinstance(value.value, str) or value.value is Ellipsis
        )
        indent = " " * (node.col_offset + 4)
        row = first.lineno - 1
        before = lines[row][: first.col_offset]
        if before.strip():
            # `def f(...) -> T: ...` ends its header on the body's line: split it there.
            edits.append((row, first.end_lineno, [before.rstrip()] + quoted(doc, indent)))
        elif replaceable:
            edits.append((row, first.end_lineno, quoted(doc, indent)))
        else:
            edits.append((row, row, quoted(doc, indent)))
    for start, end, replacement in sorted(edits, reverse=True):
        lines[start:end] = replacement
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only say whether the stubs are in sync")
    args = parser.parse_args()
    from rispa import _rispa

    text = STUBS.read_text()
    new = synced(text, _rispa)
    if args.check:
        if new != text:
            print(f"{STUBS} is out of sync with rispa._rispa: run scripts/sync_stub_docs.py", file=sys.stderr)
            return 1
        return 0
    STUBS.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
