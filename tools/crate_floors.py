#!/usr/bin/env python3
"""Checks the crate floors of docs/design.md against the workspace's real dependencies.

docs/design.md has a table, one line per crate, of the workspace crates it may import. This
script reads that table and `cargo metadata`, and fails, naming the crate and the dependency,
when a crate's normal or build dependencies reach a workspace crate its line does not allow, or
when a workspace crate has no line at all. Dev-dependencies (tests, examples) are not limited.

    python3 tools/crate_floors.py
"""

import json
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent


def allowed_imports():
    """{crate: set of workspace crates it may import}, from the design's floor table."""
    table = {}
    row = re.compile(r"^\| `([a-z0-9-]+)` \| (\d+) \| (.*) \|$")
    for line in (ROOT / "docs" / "design.md").read_text(encoding="utf-8").splitlines():
        m = row.match(line.strip())
        if m:
            table[m.group(1)] = set(re.findall(r"`([a-z0-9-]+)`", m.group(3)))
    return table


def main():
    meta = json.loads(
        subprocess.run(
            ["cargo", "metadata", "--no-deps", "--format-version", "1"],
            cwd=ROOT,
            check=True,
            capture_output=True,
            text=True,
        ).stdout
    )
    members = {p["name"]: p for p in meta["packages"]}
    table = allowed_imports()
    problems = []
    for name, package in sorted(members.items()):
        if name not in table:
            problems.append(f"{name}: no line in docs/design.md's crate table")
            continue
        for dep in package["dependencies"]:
            if dep["kind"] == "dev" or dep["name"] not in members:
                continue
            if dep["name"] not in table[name]:
                problems.append(
                    f"{name} imports {dep['name']}, which its floor does not allow "
                    f"(allowed: {', '.join(sorted(table[name])) or 'nothing of the workspace'})"
                )
    for name in sorted(set(table) - set(members)):
        problems.append(f"docs/design.md names {name}, which is not a workspace crate")
    for p in problems:
        print(f"crate floors: {p}", file=sys.stderr)
    if problems:
        sys.exit(1)
    print(f"crate floors: {len(members)} crates, every import allowed by docs/design.md")


if __name__ == "__main__":
    main()
