"""``rispa recover`` end to end on damaged files, the decompression caps and
the PNG cap, at the process boundary: the README's form, exit codes, one
``error:`` line, what a damaged file keeps.

The recordings are written by the foreign ``mcap`` package (small chunks, zstd),
so recover is checked on any MCAP file, not only rispa's. Which chunk is
damaged, and how, is drawn at random on every run; a failure prints it.
"""

from __future__ import annotations

import json
import random
import struct
import subprocess
import sys
from pathlib import Path

import zstandard
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from support import rispa_cli

#: Messages per chunk of the test recordings.
PER_CHUNK = 25
#: Time between messages (ns).
STEP_NS = 50_000_000
START_NS = 1_700_000_000_000_000_000


def _write(path: Path, chunks: int) -> None:
    """A rispa-shaped recording of `chunks` chunks of PER_CHUNK commands."""
    with open(path, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD, chunk_size=1 << 30)
        writer.start()
        schema = writer.register_schema("rispa.Command", "jsonschema", b"{}")
        channel = writer.register_channel("/rispa/command", "json", schema)
        for k in range(chunks * PER_CHUNK):
            body = json.dumps({"timestamp": {"sec": 0, "nsec": 0}, "pressure_kpa": [float(k), 1.0]}).encode()
            writer.add_message(channel, log_time=START_NS + k * STEP_NS, data=body, publish_time=START_NS + k * STEP_NS)
            if (k + 1) % PER_CHUNK == 0:
                writer._Writer__finalize_chunk()  # one chunk per PER_CHUNK messages
        writer.finish()


def _chunks(data: bytes) -> list[tuple[int, int]]:
    """Offset and size (head included) of each top-level chunk record."""
    spans, at = [], 8
    while at + 9 <= len(data):
        opcode, length = data[at], struct.unpack_from("<Q", data, at + 1)[0]
        if opcode == 0x06:
            spans.append((at, 9 + length))
        if opcode == 0x02:
            break
        at += 9 + length
    return spans


def _kept(path: Path) -> list[int]:
    with open(path, "rb") as stream:
        return [int(json.loads(m.data)["pressure_kpa"][0]) for _, _, m in make_reader(stream).iter_messages()]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(rispa_cli()), *args], capture_output=True, text=True, timeout=120)


#: Runs the command given as arguments and prints its exit code, stderr and
#: peak resident set (KiB): a child of its own, so no other test's command counts.
_MEASURED = """
import json, resource, subprocess, sys
done = subprocess.run(sys.argv[1:], capture_output=True, text=True, timeout=120)
peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
print(json.dumps([done.returncode, done.stderr, peak]))
"""


def _run_measured(*args: str) -> tuple[subprocess.CompletedProcess[str], int]:
    """`_run`, and the command's peak resident set in KiB."""
    done = subprocess.run([sys.executable, "-c", _MEASURED, str(rispa_cli()), *args], capture_output=True, text=True, timeout=180)
    code, stderr, peak_kib = json.loads(done.stdout)
    return subprocess.CompletedProcess(args, code, "", stderr), peak_kib


def _one_error_line(result: subprocess.CompletedProcess[str]) -> str:
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), result.stderr
    assert "panicked" not in result.stderr
    return lines[0]


def _damage(data: bytearray, spans: list[tuple[int, int]], chunk: int) -> str:
    """Damages `chunk` at random (a flipped bit or a wrong length) and cuts the
    end off, as a kill does (the footer and summary go); returns how."""
    how = random.choice(["flip", "length"])
    at, size = spans[chunk]
    if how == "flip":
        data[at + 9 + random.randrange(40, size - 9)] ^= 1 << random.randrange(8)
    else:
        data[at + 1 : at + 9] = struct.pack("<Q", random.randrange(1, 1 << 40))
    del data[spans[-1][0] + spans[-1][1] :]
    return how


def test_a_foreign_partial_whose_channel_records_are_damaged_is_refused_and_kept(tmp_path):
    # Written by the `mcap` package, the partial has its channels only in the
    # chunk that first used them (rispa's writer copies them into every
    # chunk: see test_faults). Without them no message can be written under
    # its topic, so recover refuses in one line and the partial stays as it was.
    output = tmp_path / "X.mcap"
    partial = tmp_path / "X.mcap.partial"
    _write(partial, 4)
    data = bytearray(partial.read_bytes())
    how = _damage(data, _chunks(bytes(data)), 0)
    partial.write_bytes(bytes(data))
    result = _run("recover", str(partial), "-o", str(output))
    assert result.returncode == 1, (how, result.stderr)
    assert "lost their channel" in _one_error_line(result), how
    assert partial.read_bytes() == bytes(data)
    assert not output.exists() and not (tmp_path / "X.mcap.recovering").exists()


def test_the_readme_form_restores_a_damaged_partial_into_its_own_name(tmp_path):
    output = tmp_path / "X.mcap"
    partial = tmp_path / "X.mcap.partial"
    _write(partial, 4)
    data = bytearray(partial.read_bytes())
    spans = _chunks(bytes(data))
    assert len(spans) == 4
    # Chunk 0 holds the channel records; its damage is the previous test's case.
    damaged = random.randrange(1, 4)
    how = _damage(data, spans, damaged)
    partial.write_bytes(bytes(data))
    result = _run("recover", str(partial), "-o", str(output))
    assert result.returncode == 0, (damaged, how, result.stderr)
    kept = _kept(output)
    intact = [k for k in range(4 * PER_CHUNK) if k // PER_CHUNK != damaged]
    assert set(intact) <= set(kept) <= set(range(4 * PER_CHUNK)), (damaged, how)
    assert kept == sorted(set(kept))
    if set(kept) != set(range(4 * PER_CHUNK)):
        assert str(START_NS) not in result.stdout
        if damaged == 3 and how == "length" and "skipped" not in result.stdout:
            # The last chunk's length run past the end looks like a cut end:
            # nothing after it to resynchronise on, so only the end was lost.
            assert "reading stopped at: the file ends inside a record" in result.stdout, result.stdout
            assert not (tmp_path / "X.mcap.damaged").exists()
        else:
            # What was skipped is said in seconds from the start, not in nanoseconds.
            assert "skipped" in result.stdout and " s" in result.stdout, result.stdout
            assert (tmp_path / "X.mcap.damaged").exists()
    assert not partial.exists()


def test_recover_refuses_its_own_input_as_output(tmp_path):
    path = tmp_path / "run.mcap"
    _write(path, 2)
    before = path.read_bytes()
    result = _run("recover", str(path), "-o", str(path))
    assert result.returncode == 1
    assert "being recovered" in _one_error_line(result)
    assert path.read_bytes() == before


def _bomb(path: Path, chunks: int, uncompressed_bytes: int) -> None:
    """An MCAP file whose chunks each really decompress to `uncompressed_bytes` of zeros."""
    compressor = zstandard.ZstdCompressor(level=19)
    frame = compressor.compress(bytes(uncompressed_bytes))
    out = bytearray(b"\x89MCAP0\r\n")
    out += b"\x01" + struct.pack("<Q", 8) + bytes(8)
    for _ in range(chunks):
        body = struct.pack("<QQQI", 0, 0, uncompressed_bytes, 0) + struct.pack("<I", 4) + b"zstd"
        body += struct.pack("<Q", len(frame)) + frame
        out += b"\x06" + struct.pack("<Q", len(body)) + body
    path.write_bytes(bytes(out))


def test_a_decompression_bomb_is_refused_at_once(tmp_path):
    bomb = tmp_path / "bomb.mcap"
    _bomb(bomb, 4, 1 << 30)
    assert bomb.stat().st_size < 200_000
    # Refused before anything is decompressed: each command's peak resident
    # set stays far below the GiB a chunk claims (KiB on Linux).
    for args in (["info", "--json", str(bomb)], ["plot", str(bomb), "-o", str(tmp_path / "b.svg")]):
        result, peak_kib = _run_measured(*args)
        assert result.returncode == 1, result.stderr
        assert "decompress" in _one_error_line(result)
        assert peak_kib < 300_000, (args, peak_kib)
    result, peak_kib = _run_measured("recover", str(bomb), "-o", str(tmp_path / "out.mcap"))
    assert result.returncode == 1
    assert "nothing to recover" in _one_error_line(result)
    assert not (tmp_path / "out.mcap").exists()
    assert peak_kib < 300_000, peak_kib


def test_a_png_beyond_the_cap_is_one_line_and_exit_1(tmp_path):
    output = tmp_path / "big.png"
    result = _run("plot", "--kind", "design", "--width-px", "6000", "--height-px", "6000", "--png-scale", "8", "-o", str(output))
    assert result.returncode == 1, result.stderr
    line = _one_error_line(result)
    assert "64 megapixels" in line and "48000 x 48000" in line, line
    assert not output.exists()
