"""Hand-written mutations that cargo-mutants does not generate, each checked against its tests.

Issue 15 named four mutations that survived the whole suite. Each entry
below replaces one piece of text (which must occur exactly once), runs the
tests that cover it, and restores the file; the mutation is *caught* when the
tests fail, *missed* when they pass, *unviable* when it does not build.

Run by ``scripts/mutants.sh named``; results go to
``target/mutants/named/results.json`` and into MUTANTS.md.
"""

from __future__ import annotations

import datetime
import json
import pathlib
import subprocess
import sys

# (what, file, old text, new text, test command)
MUTATIONS = [
    (
        "I2cRig::vent_all stops at the first channel that fails",
        "crates/rispa-hw/src/i2c_rig.rs",
        "            if let Err(e) = ch.valve.vent_on_channel(i) {\n"
        "                first_error.get_or_insert(e);\n",
        "            if let Err(e) = ch.valve.vent_on_channel(i) {\n"
        "                return Err(e);\n",
        "cargo test --test it lab::sim_rig::vent",
    ),
    (
        "analysis::stats: the spread over repeats zeroed",
        "crates/rispa-analysis/src/analysis.rs",
        ".then(|| (variances.iter().sum::<f64>() / variances.len() as f64).sqrt());",
        ".then(|| 0.0);",
        "cargo test -p rispa-analysis --lib analysis::",
    ),
    (
        "analysis::stats: the median settling time replaced by the last × 1.5",
        "crates/rispa-analysis/src/analysis.rs",
        "settling_time_secs: optional_median(&settling),",
        "settling_time_secs: settling.last().map(|t| t * 1.5),",
        "cargo test -p rispa-analysis --lib analysis::",
    ),
    (
        "analysis::stats: the tracking deviation doubled",
        "crates/rispa-analysis/src/analysis.rs",
        "tracking_error_std: moving.then(|| std_dev(&errors)),",
        "tracking_error_std: moving.then(|| 2.0 * std_dev(&errors)),",
        "cargo test -p rispa-analysis --lib analysis::",
    ),
]


def main() -> int:
    root = pathlib.Path(__file__).resolve().parent.parent
    out = root / "target" / "mutants" / "named"
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for k, (what, file, old, new, test) in enumerate(MUTATIONS):
        path = root / file
        original = path.read_text()
        if original.count(old) != 1:
            print(
                f"{file}: the text of '{what}' occurs {original.count(old)} times, "
                "not once: update scripts/named_mutants.py",
                file=sys.stderr,
            )
            return 1
        print(f"== {what}: {test}", file=sys.stderr)
        try:
            path.write_text(original.replace(old, new))
            run = subprocess.run(
                ["nice", "-n", "5", *test.split()],
                cwd=root,
                capture_output=True,
                text=True,
            )
        finally:
            path.write_text(original)
        log = run.stdout + run.stderr
        (out / f"{k}.log").write_text(log)
        if run.returncode == 0:
            outcome = "missed"
        elif "test result: FAILED" in log or "panicked" in log:
            outcome = "caught"
        else:
            outcome = "unviable"
        print(f"   {outcome}", file=sys.stderr)
        results.append({"what": what, "file": file, "test": test, "outcome": outcome})
    (out / "results.json").write_text(
        json.dumps(
            {
                "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                "results": results,
            },
            indent=1,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
