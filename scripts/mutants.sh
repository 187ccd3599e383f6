#!/usr/bin/env bash
# Mutation testing of named modules with cargo-mutants; the counts go into MUTANTS.md.
#
#   scripts/mutants.sh                  # the default modules: safety mock-vent analysis calibration staircase
#   scripts/mutants.sh safety analysis  # the named ones
#   scripts/mutants.sh --list safety    # the mutants of a module, nothing built
#   scripts/mutants.sh --table          # only rewrite MUTANTS.md from earlier runs
#   scripts/mutants.sh named            # issue 15's hand-written mutations
#   MUTANTS_ITERATE=1 scripts/mutants.sh safety  # only what the last run did not catch
#   MUTANTS_SHARD=0/8 scripts/mutants.sh calibration  # a sample: every 8th mutant
#   MUTANTS_TIMEOUT=120 scripts/mutants.sh riccati-solvers  # a hung mutant's limit, in s
#
# Modules: safety, mock-vent, analysis, calibration, staircase, riccati-checks, riccati-solvers,
# discretize, simulate, mcap.
# (safety and mock-vent together are the safety layer: two runs, as their
# tests live in different targets.)
# `named` runs scripts/named_mutants.py: mutations that once survived the
# whole suite and that cargo-mutants does not generate (vent_all stopping at
# the first failed DAC, ...), each applied alone against the tests covering it.
#
# cargo-mutants runs in place (--in-place, so one mutant at a time): it edits this checkout's
# source files one mutant at a time and reuses target/, which a copy of the
# tree would build again from nothing. Do not edit, commit or run cargo in the
# checkout while it runs; it restores every file after each mutant, and this
# script checks that afterwards. Each module runs only the tests that cover it
# (one test target, a name filter), so that a mutant takes well under a minute
# to build and test; the command of every run is written to MUTANTS.md.
#
# With MUTANTS_ITERATE=1 a module's run tests only the mutants its last run
# did not catch (cargo-mutants --iterate); the counts of the earlier runs are
# kept in target/mutants/<module>/previous_counts.json and added in the table.
#
# With MUTANTS_SHARD=k/n a module's run tests only shard k of n, dealt
# round-robin (mutant i goes to shard i % n), so that the shard is a sample
# spread evenly over the module's files and functions; its results go to
# target/mutants/<module>.shard-<k>-of-<n>/. The table adds up every shard of
# one n that has results (a larger sample), says which shards they are and
# gives a 95 % interval for the whole module's score. MUTANTS_ITERATE=1 with
# MUTANTS_SHARD=k/n retests exactly what that shard did not catch. A mutant's
# name holds its line, so the names are first carried along the edits since
# the shard's last run (scripts/mutant_names.py, from the commit it recorded);
# one whose line an edit changed or removed stops the retest, unless
# MUTANTS_DROP_GONE=1, which drops it from the sample and lists it in the table.
#
# Results: target/mutants/<module>/mutants.out/ (outcomes.json, missed.txt, logs).
# The table in MUTANTS.md between the `mutants:begin` and `mutants:end`
# markers is rewritten; everything else in the file is kept. A module with
# no results under target/mutants (run on another machine, or before target/
# was cleaned) keeps its row, command and missed list from the table already
# there, and so do the named mutations: a run of one module leaves the
# others' figures as they were.
set -euo pipefail

cd "$(dirname "$0")/.."
root=$(pwd)
out_root="$root/target/mutants"
doc="$root/MUTANTS.md"
export CARGO_BUILD_JOBS="${CARGO_BUILD_JOBS:-1}"

if ! command -v cargo-mutants >/dev/null 2>&1; then
    echo "cargo-mutants is missing: installing it from crates.io" >&2
    nice -n 5 cargo install cargo-mutants --locked
fi

all_modules=(safety mock-vent analysis calibration staircase riccati-checks riccati-solvers discretize simulate mcap)
default_modules=(safety mock-vent analysis calibration staircase)

# module_args NAME: sets `args` (what to mutate, which tests) and `what` (a description).
module_args() {
    case "$1" in
        safety)
            what="SafeRig and ValveLimits (safety.rs), I2cRig::vent_all, the I2C valves' vent (drivers/valve.rs)"
            args=(-p rispa-hw
                -f crates/rispa-hw/src/safety.rs
                -f crates/rispa-hw/src/i2c_rig.rs
                -f crates/rispa-hw/src/drivers/valve.rs
                --re 'safety\.rs:|vent'
                -C --test=it
                -- -- safe_rig:: valve::)
            ;;
        mock-vent)
            what="the mock rig's vent (mock.rs vent_all)"
            args=(-p rispa-hw -f crates/rispa-hw/src/mock.rs --re vent
                -C --lib
                -- -- mock::tests::)
            ;;
        analysis)
            what="the paper's tables from a recording (rispa-analysis analysis.rs)"
            args=(-p rispa-analysis -f crates/rispa-analysis/src/analysis.rs
                -C --lib
                -- -- analysis::)
            ;;
        calibration)
            what="fits and calibration files (rispa-analysis calibration.rs)"
            args=(-p rispa-analysis -f crates/rispa-analysis/src/calibration.rs
                -C --lib
                -- -- calibration::)
            ;;
        staircase)
            what="the calibration staircase on a rig (rispa-lab staircase.rs)"
            args=(-p rispa-lab -f crates/rispa-lab/src/staircase.rs
                -C --lib
                -- -- staircase::)
            ;;
        riccati-checks)
            what="the Riccati solvers' input and result checks (rispa-core riccati/checks.rs)"
            args=(-p rispa-core -f crates/rispa-core/src/riccati/checks.rs
                -C --lib
                -- -- riccati::)
            ;;
        riccati-solvers)
            # About 4,800 mutants (15-20 s each): run as a sample,
            # MUTANTS_SHARD=k/n.
            what="the Riccati solvers: CARE, DARE, Schur, sign, structured, circulant, dense, finite horizon, LQR, residual (rispa-core riccati/, all but checks.rs)"
            args=(-p rispa-core)
            local f
            for f in care circulant dare dense finite general lqr mod residual schur sign structure; do
                args+=(-f "crates/rispa-core/src/riccati/$f.rs")
            done
            # The unit tests and rispa-core's Riccati integration tests
            # (crates/rispa-core/tests/riccati/), but not the two SciPy
            # reference runs there, which take two minutes unoptimised.
            args+=(-C --lib -C --test=riccati
                -- -- riccati:: solvers:: structure:: general:: finite:: --skip reference::)
            ;;
        discretize)
            what="zero-order hold and the engine (rispa-core discretize.rs)"
            args=(-p rispa-core -f crates/rispa-core/src/discretize.rs
                -C --lib
                -- -- discretize::)
            ;;
        simulate)
            what="the closed-loop simulator and RK4 (rispa-core simulate.rs, integrate.rs)"
            args=(-p rispa-core
                -f crates/rispa-core/src/simulate.rs
                -f crates/rispa-core/src/integrate.rs
                -C --lib
                -- -- simulate:: integrate::)
            ;;
        mcap)
            what="the MCAP reader and writer (rispa-mcap reader.rs, writer.rs)"
            args=(-p rispa-mcap
                -f crates/rispa-mcap/src/reader.rs
                -f crates/rispa-mcap/src/writer.rs
                -C --lib)
            ;;
        *)
            echo "unknown module '$1' (known: ${all_modules[*]})" >&2
            exit 2
            ;;
    esac
}

# quoted ARGS...: the arguments as one shell line.
quoted() {
    local line="" a
    for a in "$@"; do
        if [[ "$a" =~ ^[A-Za-z0-9_./:=,+-]+$ ]]; then
            line+="$a "
        else
            line+="'${a//\'/\'\\\'\'}' "
        fi
    done
    printf '%s' "${line% }"
}

# list_mutants NAME: the names of the module's mutants in the source as it is.
list_mutants() {
    module_args "$1"
    # Only the filters: everything from -C on is about tests.
    local filters=() a
    for a in "${args[@]}"; do
        [ "$a" = "-C" ] && break
        filters+=("$a")
    done
    cargo mutants --list "${filters[@]}"
}

run_module() {
    local name=$1 label=$1
    if [ -n "${MUTANTS_SHARD:-}" ]; then
        if ! [[ "$MUTANTS_SHARD" =~ ^([0-9]+)/([1-9][0-9]*)$ ]] ||
            [ "${BASH_REMATCH[1]}" -ge "${BASH_REMATCH[2]}" ]; then
            echo "MUTANTS_SHARD must be k/n with 0 <= k < n, not '$MUTANTS_SHARD'" >&2
            exit 2
        fi
        label="$name.shard-${BASH_REMATCH[1]}-of-${BASH_REMATCH[2]}"
    fi
    # cargo-mutants' own limit is five times the baseline's test time, which
    # under load is minutes per hanging mutant; MUTANTS_TIMEOUT sets it.
    local timeout=()
    if [ -n "${MUTANTS_TIMEOUT:-}" ]; then
        if ! [[ "$MUTANTS_TIMEOUT" =~ ^[1-9][0-9]*$ ]]; then
            echo "MUTANTS_TIMEOUT must be a whole number of seconds, not '$MUTANTS_TIMEOUT'" >&2
            exit 2
        fi
        timeout=(--timeout "$MUTANTS_TIMEOUT")
    fi
    local dir="$out_root/$label"
    module_args "$name"
    mkdir -p "$dir"
    # --in-place runs one mutant at a time: cargo-mutants refuses it with --jobs.
    local iterate=() retest_shard=false
    if [ "${MUTANTS_ITERATE:-0}" = 1 ] && [ -f "$dir/mutants.out/outcomes.json" ]; then
        if [ -f "$dir/shard.txt" ]; then
            # After a shard, --iterate would deal the mutants its catches
            # left into shards anew: another sample. Retest exactly what the
            # shard did not catch instead (the table counts only those; a
            # second retest keeps to the first one's list).
            retest_shard=true
            cat "$dir/mutants.out/missed.txt" "$dir/mutants.out/timeout.txt" 2>/dev/null \
                | sed '/^$/d' | sort -u >"$dir/retest.new"
            if [ -f "$dir/retest.txt" ]; then
                sort -u "$dir/retest.txt" | comm -12 - "$dir/retest.new" >"$dir/retest.tmp"
                mv "$dir/retest.tmp" "$dir/retest.new"
            fi
            # The names hold lines: carry them along the edits since the last
            # run (scripts/mutant_names.py). Checked before anything is
            # written, so that a refused retest leaves the results as they were.
            list_mutants "$name" | sort -u >"$dir/current.tmp"
            local base lost
            base=$(cat "$dir/commit.txt" 2>/dev/null || echo HEAD)
            if python3 scripts/mutant_names.py "$base" "$dir/retest.new" "$dir/current.tmp" \
                >"$dir/retest.mapped" 2>"$dir/lost.tmp"; then
                lost=""
            else
                lost=$(cat "$dir/lost.tmp")
            fi
            rm -f "$dir/current.tmp" "$dir/lost.tmp"
            if [ -n "$lost" ]; then
                if [ "${MUTANTS_DROP_GONE:-0}" = 1 ] && ! grep -qv "its line was changed or removed\|not a mutant any more" <<<"$lost"; then
                    # Kept in the table's list of what left the sample.
                    sed "s/^/$(git rev-parse --short HEAD): /" <<<"$lost" >>"$dir/dropped.txt"
                    echo "dropped, their code is gone since $base:" >&2
                    echo "$lost" >&2
                else
                    rm -f "$dir/retest.new" "$dir/retest.mapped"
                    echo "these mutants of the last run cannot be retested on the source as it is:" >&2
                    echo "$lost" >&2
                    echo "MUTANTS_DROP_GONE=1 drops those whose code is gone (the table lists them);" \
                        "or run the shard again from the start (without MUTANTS_ITERATE)" >&2
                    exit 1
                fi
            fi
        fi
        # Add what the last run caught (or found unviable) to the earlier
        # counts; after a shard's retest, only the mutants it retested.
        python3 - "$dir" <<'PY'
import json, pathlib, sys
d = pathlib.Path(sys.argv[1])
prev = d / "previous_counts.json"
counts = json.loads(prev.read_text()) if prev.exists() else {"CaughtMutant": 0, "Unviable": 0}
retest = d / "retest.txt"
wanted = set(retest.read_text().splitlines()) if retest.exists() else None
for o in json.loads((d / "mutants.out" / "outcomes.json").read_text())["outcomes"]:
    scenario = o.get("scenario")
    if not isinstance(scenario, dict) or o.get("summary") not in counts:
        continue
    if wanted is not None and scenario.get("Mutant", {}).get("name") not in wanted:
        continue
    counts[o["summary"]] += 1
prev.write_text(json.dumps(counts))
PY
        if $retest_shard; then
            rm -f "$dir/retest.new"
            mv "$dir/retest.mapped" "$dir/retest.txt"
            iterate=(--re "$(python3 -c 'import re, sys
print("^(" + "|".join(re.escape(l.rstrip("\n")) for l in open(sys.argv[1])) + ")$")' "$dir/retest.txt")")
        else
            rm -f "$dir/retest.txt"
            iterate=(--iterate)
        fi
    else
        rm -f "$dir/previous_counts.json" "$dir/retest.txt"
    fi
    local shard=()
    $retest_shard || rm -f "$dir/shard.txt"
    if [ -n "${MUTANTS_SHARD:-}" ] && ! $retest_shard; then
        shard=(--shard "$MUTANTS_SHARD" --sharding round-robin)
        echo "$MUTANTS_SHARD" >"$dir/shard.txt"
    fi
    # The mutated crate is compiled at opt-level 0 (the workspace builds its
    # own crates at 2): a mutant then rebuilds in seconds instead of half a
    # minute, and the dev profile's overflow checks and debug assertions are
    # the same at either level. Only that crate changes: its dependencies are
    # the ones `cargo test` already built.
    local crate=${args[1]}
    local cmd=(nice -n 5 cargo mutants --in-place --no-shuffle "${iterate[@]}" "${shard[@]}"
        "${timeout[@]}" --minimum-test-timeout 60 -o "target/mutants/$label"
        "--cargo-arg=--config=profile.dev.package.$crate.opt-level=0" "${args[@]}")
    quoted "${cmd[@]}" >"$dir/command.txt"
    # What the mutant names refer to, for a later retest (mutant_names.py).
    if git diff --quiet HEAD -- crates; then
        git rev-parse HEAD >"$dir/commit.txt"
    else
        echo "uncommitted changes under crates/" >"$dir/commit.txt"
    fi
    date -u +"%Y-%m-%d %H:%M UTC" >"$dir/date.txt"
    echo "== $label: $(cat "$dir/command.txt")" >&2
    # cargo-mutants exits 2 when mutants were missed, 3 on timeouts: the table says which.
    local status=0
    "${cmd[@]}" || status=$?
    echo "$status" >"$dir/exit.txt"
    if grep -rl "changed by cargo-mutants" crates src tests 2>/dev/null; then
        echo "cargo-mutants left a mutation in the files above: restore them (git checkout -- FILE)" >&2
        exit 1
    fi
    if [ "$status" -ne 0 ] && [ "$status" -ne 2 ] && [ "$status" -ne 3 ]; then
        echo "cargo-mutants failed on $label (exit $status): see $dir/mutants.out/debug.log" >&2
        exit "$status"
    fi
}

# The table of every module, from the outcomes.json files present.
write_table() {
    python3 - "$out_root" "$doc" "${all_modules[@]}" <<'PY'
import json, math, pathlib, re, sys

def wilson(k, n, z=1.96):
    """The 95 % Wilson interval of a proportion k/n, in percent."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return 100 * max(0.0, centre - half), 100 * min(1.0, centre + half)

out_root, doc = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
modules = sys.argv[3:]
text = doc.read_text() if doc.exists() else "# Mutation testing\n\n"
begin, end = "<!-- mutants:begin", "<!-- mutants:end -->"

def earlier_block():
    """The row, command and missed-list entry of each module in the table
    already in the file: a module with no results under target/mutants (run
    on another machine, or before target/ was cleaned) keeps them."""
    rows, commands, missed, named = {}, {}, [], []
    if begin not in text or end not in text:
        return rows, commands, missed, named
    lines = text[text.index(begin): text.index(end)].splitlines()
    section = "table"
    for line in lines:
        if line.startswith("Score = caught"):
            section = "commands"
        elif line.startswith("Missed in the last run"):
            section = "missed"
        elif line.startswith("| named mutation") or line.startswith("Named mutations"):
            section = "named"
        elif section == "table" and line.startswith("| ") and not line.startswith("| module"):
            rows[line.split("|")[1].strip()] = line
        elif section == "commands" and line.startswith("- "):
            commands.setdefault(re.split(r"[ :(,]", line[2:], maxsplit=1)[0], []).append(line)
        elif section == "missed":
            if line.startswith("- "):
                missed.append([line])
            elif missed:
                missed[-1].append(line)
        if section == "named":
            named.append(line)
    for entry in missed:
        while entry and not entry[-1].strip():
            entry.pop()
    return rows, commands, missed, named

def entry_modules(entry):
    """The modules a missed-list entry is about (`- safety, mock-vent: none`)."""
    head = entry[0][2:].split(":", 1)[0]
    return {w.split(" ")[0] for w in head.split(", ")}

old_rows, old_commands, old_missed, old_named = earlier_block()
rows = ["| module | caught | missed | unviable | timeout | score | run on |",
        "| --- | ---: | ---: | ---: | ---: | ---: | --- |"]
commands, missed_lists, kept = [], [], set()

def read_run(d):
    """Counts, missed names, date, command line and whether it iterated, of one run."""
    counts = {"CaughtMutant": 0, "MissedMutant": 0, "Unviable": 0, "Timeout": 0}
    missed = []
    # A shard's retest: only the mutants retested count (cargo-mutants' --re
    # also lets through some field deletions outside the list).
    retest = d / "retest.txt"
    wanted = set(retest.read_text().splitlines()) if retest.exists() else None
    for o in json.loads((d / "mutants.out" / "outcomes.json").read_text())["outcomes"]:
        scenario = o.get("scenario")
        if not isinstance(scenario, dict) or "Mutant" not in scenario:
            continue  # the baseline
        if wanted is not None:
            if scenario["Mutant"].get("name") not in wanted:
                continue
        summary = o.get("summary")
        counts[summary] = counts.get(summary, 0) + 1
        if summary == "MissedMutant":
            # The name is `file:line:column: what` already.
            missed.append(scenario["Mutant"].get("name", ""))
    prev = d / "previous_counts.json"
    if prev.exists():  # a run with --iterate: add what the earlier runs caught
        for k, v in json.loads(prev.read_text()).items():
            counts[k] = counts.get(k, 0) + v
    date = (d / "date.txt").read_text().strip() if (d / "date.txt").exists() else ""
    command = (d / "command.txt").read_text().strip() if (d / "command.txt").exists() else None
    dropped = (d / "dropped.txt").read_text().splitlines() if (d / "dropped.txt").exists() else []
    return counts, missed, date, command, prev.exists(), dropped

def shard_of(d):
    """(k, n) of a shard's results, None for a run of the whole module."""
    f = d / "shard.txt"
    if not f.exists():
        return None
    k, n = f.read_text().strip().split("/")
    return int(k), int(n)

for name in modules:
    # A run of the whole module if there is one, else every shard's run
    # (`<module>.shard-<k>-of-<n>`, or `<module>` itself from before shards
    # had directories of their own).
    candidates = [out_root / name] + sorted(out_root.glob(f"{name}.shard-*-of-*"))
    runs = [d for d in candidates if (d / "mutants.out" / "outcomes.json").exists()]
    whole = [d for d in runs if shard_of(d) is None]
    runs = whole[:1] if whole else runs
    if not runs:
        if name in old_rows and "not run" not in old_rows[name]:
            rows.append(old_rows[name])
            commands.extend(old_commands.get(name, []))
            kept.add(name)
        else:
            rows.append(f"| {name} | | | | | not run | |")
        continue
    shards = sorted(shard_of(d) for d in runs if shard_of(d) is not None)
    if len({n for _, n in shards}) > 1:
        sys.exit(f"{name}: shards of different sizes ({shards}) do not add up to one sample; "
                 f"remove the results of one size under {out_root}")
    counts = {"CaughtMutant": 0, "MissedMutant": 0, "Unviable": 0, "Timeout": 0}
    missed, dates, dropped = [], [], []
    for d in runs:
        c, m, date, command, iterated, gone = read_run(d)
        dropped += gone
        for k, v in c.items():
            counts[k] = counts.get(k, 0) + v
        missed += m
        dates.append(date)
        if command is not None:
            which = f", shard {shard_of(d)[0]}/{shard_of(d)[1]}" if shard_of(d) else ""
            again = " (iterating on an earlier run)" if iterated else ""
            commands.append(f"- {name}{which}{again}: `{command}`")
    caught, miss = counts["CaughtMutant"], counts["MissedMutant"]
    score = f"{100.0 * caught / (caught + miss):.1f} %" if caught + miss else "–"
    if shards and caught + miss:
        lo, hi = wilson(caught, caught + miss)
        which = ", ".join(str(k) for k, _ in shards)
        word = "shard" if len(shards) == 1 else "shards"
        score += f" ({word} {which} of {shards[0][1]}; module: {lo:.0f}–{hi:.0f} %)"
    date = max(dates)
    rows.append(f"| {name} | {caught} | {miss} | {counts['Unviable']} | {counts['Timeout']} | {score} | {date} |")
    if missed:
        missed_lists.append(f"- {name}:\n" + "\n".join(f"  - `{m}`" for m in missed))
    else:
        missed_lists.append(f"- {name}: none")
    if dropped:
        # `commit: name (why)`: missed by the sample, then their code went.
        missed_lists[-1] += ("\n  - left the sample, missed until an edit removed their code"
                             " (commit of the edit's retest, the mutant, why):\n"
                             + "\n".join(f"    - `{g}`" for g in dropped))
# Entries of the earlier list about modules whose rows were kept, in front.
missed_lists = ["\n".join(e) for e in old_missed if entry_modules(e) & kept] + missed_lists

named = out_root / "named" / "results.json"
if named.exists():
    n = json.loads(named.read_text())
    named_rows = ["| named mutation | outcome | test |", "| --- | --- | --- |"]
    named_rows += [f"| {r['what']} | {r['outcome']} | `{r['test']}` |" for r in n["results"]]
    named_rows += ["", f"(`scripts/mutants.sh named`, {n['date']})"]
elif old_named:
    named_rows = old_named
else:
    named_rows = ["Named mutations (`scripts/mutants.sh named`): not run."]
block = "\n".join(["<!-- mutants:begin (written by scripts/mutants.sh) -->", *rows, "",
                   "Score = caught / (caught + missed). Commands, at the workspace root:", "",
                   *commands, "", "Missed in the last run of each module:", "",
                   *(missed_lists or ["- none"]), "", *named_rows, "<!-- mutants:end -->"])
if begin in text and end in text:
    head = text[: text.index(begin)]
    tail = text[text.index(end) + len(end):]
    text = head + block + tail
else:
    text = text.rstrip("\n") + "\n\n" + block + "\n"
doc.write_text(text)
print(f"wrote {doc}")
PY
}

list_only=false
table_only=false
modules=()
for a in "$@"; do
    case "$a" in
        --list) list_only=true ;;
        --table) table_only=true ;;
        -h|--help) sed -n '2,/^set -euo pipefail/{/^set -euo/!p}' "$0"; exit 0 ;;
        *) modules+=("$a") ;;
    esac
done
[ ${#modules[@]} -gt 0 ] || modules=("${default_modules[@]}")

if $table_only; then
    write_table
    exit 0
fi
for m in "${modules[@]}"; do
    if [ "$m" = named ]; then
        python3 scripts/named_mutants.py
        write_table
    elif $list_only; then
        list_mutants "$m"
    else
        run_module "$m"
        write_table
    fi
done
