#!/usr/bin/env python3
"""Carries cargo-mutants' mutant names from one commit to the source as it is.

A mutant's name holds its place, `file:line:column: what`, so an edit above
it renames it. For a retest, the names of what an earlier run missed are
moved along `git diff` (unchanged lines shift by the lines added or removed
above them); a mutant on a line the edit changed or removed has no name any
more, and neither has one whose moved name cargo-mutants no longer lists.

    mutant_names.py COMMIT NAMES CURRENT

COMMIT is the commit the earlier run tested, NAMES a file of its names,
CURRENT a file of the names `cargo mutants --list` gives now. Prints the
moved names, one per line, in the order of NAMES, and lists on stderr the
names that could not be carried over, with why; exits 1 if there are any.
"""

import re
import subprocess
import sys

NAME = re.compile(r"^(?P<file>[^:]+):(?P<line>\d+):(?P<col>\d+):(?P<rest>.*)$")
HUNK = re.compile(r"^@@ -(\d+)(?:,(\d+))? \+(\d+)(?:,(\d+))? @@")


def hunks(commit, path):
    """(old start, old count, new start, new count) of each change to `path`."""
    diff = subprocess.run(
        ["git", "diff", "-U0", "--no-color", commit, "--", path],
        check=True, capture_output=True, text=True,
    ).stdout
    out = []
    for line in diff.splitlines():
        m = HUNK.match(line)
        if m:
            old_start, old_count, new_start, new_count = m.groups()
            out.append((int(old_start), 1 if old_count is None else int(old_count),
                        int(new_start), 1 if new_count is None else int(new_count)))
    return out


def moved(line, changes):
    """The line's number now, or None if the edit changed or removed it."""
    shift = 0
    for old_start, old_count, new_start, new_count in changes:
        if old_count == 0:
            # Lines added after old line `old_start`.
            if line > old_start:
                shift += new_count
            continue
        if line < old_start:
            break
        if line < old_start + old_count:
            return None
        shift += new_count - old_count
    return line + shift


def main():
    commit, names_path, current_path = sys.argv[1:4]
    known = subprocess.run(["git", "rev-parse", "--verify", "--quiet", commit + "^{commit}"],
                           capture_output=True)
    if known.returncode != 0:
        print(f"the last run's source is not a commit ({commit}): its names cannot be moved",
              file=sys.stderr)
        sys.exit(2)
    current = set(open(current_path).read().splitlines())
    cache, carried, lost = {}, [], []
    for name in open(names_path).read().splitlines():
        if not name.strip():
            continue
        m = NAME.match(name)
        if not m:
            lost.append(f"{name} (not a mutant name)")
            continue
        path = m["file"]
        if path not in cache:
            cache[path] = hunks(commit, path)
        line = moved(int(m["line"]), cache[path])
        new = None if line is None else f"{path}:{line}:{m['col']}:{m['rest']}"
        if new is None:
            lost.append(f"{name} (its line was changed or removed)")
        elif new not in current:
            lost.append(f"{name} (now {new}, which is not a mutant any more)")
        else:
            carried.append(new)
    if carried:
        print("\n".join(carried))
    if lost:
        print("\n".join(lost), file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
