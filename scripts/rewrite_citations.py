#!/usr/bin/env python3
"""Rewrites citations of documents outside the repository so they point at docs/ inside it.

Reads the rules of docs/.citation_map.tsv (regex TAB literal replacement [TAB note]) and applies
them, in order, to every line of every file tracked by git, except the reference documents
themselves, the map and this script. Each edit stays within its line: no line is ever added or
removed, so line numbers (and compiler caches keyed on them) stay valid; the script checks this
for every file before writing it. Lines that declare a Catch2 test name (TEST_CASE, SECTION, ...)
are left alone, because ctest registers tests by those names.

Usage (from anywhere inside the repository; any python3 >= 3.6):
  python3 scripts/rewrite_citations.py            # rewrite, print every change
  python3 scripts/rewrite_citations.py --dry-run  # print what would change, write nothing
  python3 scripts/rewrite_citations.py --check    # exit 1 if any rule would still change a file
Prints `path:line` with the old and new text of every changed line, then a summary, then the
lines that still mention `../shared` or a foreign document name (data paths such as
`../shared/fixtures` in build files and commands are expected there: they are folders, not
documents, and are configurable, see docs/fixtures.md §4).
"""

import argparse
import os
import re
import subprocess
import sys

# Never rewritten: the documents the citations now point to, the map and this script.
EXCLUDED = {
    "docs/architecture.md",
    "docs/upstream.md",
    "docs/formats.md",
    "docs/toolchain.md",
    "docs/style.md",
    "docs/fixtures.md",
    "docs/.citation_map.tsv",
    "scripts/rewrite_citations.py",
}

# Catch2 test and section names: renaming them renames ctest entries.
TEST_NAME_LINE = re.compile(r"^\s*(TEST_CASE|TEMPLATE_TEST_CASE|SCENARIO|SECTION|GIVEN|WHEN|THEN)\s*\(")

# What is still worth a look after the rewrite.
RESIDUAL = re.compile(r"\.\./shared|/work/shared|\b(DESIGN|UPSTREAM|TOOLCHAIN|FORMATS|STYLE|MANIFEST)\b")


def repo_root():
    out = subprocess.run(["git", "rev-parse", "--show-toplevel"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, universal_newlines=True)
    if out.returncode != 0:
        sys.exit("rewrite_citations: not inside a git work tree: " + out.stderr.strip())
    return out.stdout.strip()


def tracked_files(root):
    out = subprocess.run(["git", "-C", root, "ls-files", "-z"], stdout=subprocess.PIPE, check=True)
    return [p for p in out.stdout.decode("utf-8").split("\0") if p]


def load_rules(path):
    rules = []
    with open(path, encoding="utf-8") as f:
        for number, raw in enumerate(f, 1):
            line = raw.rstrip("\n").rstrip("\r")
            if not line.strip() or line.startswith("#"):
                continue
            parts = line.split("\t")
            if len(parts) < 2:
                sys.exit("%s:%d: expected <regex> TAB <replacement>" % (path, number))
            pattern, replacement = parts[0], parts[1]
            if "\n" in replacement or "\r" in replacement:
                sys.exit("%s:%d: a replacement may not contain a line break" % (path, number))
            try:
                regex = re.compile(pattern)
            except re.error as e:
                sys.exit("%s:%d: bad regex %r: %s" % (path, number, pattern, e))
            rules.append((regex, replacement, number))
    if not rules:
        sys.exit(path + ": no rules")
    return rules


def read_text(path):
    """The file's text, or None for binary / non-UTF-8 files (left alone)."""
    with open(path, "rb") as f:
        data = f.read()
    if b"\0" in data:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def rewrite_line(line, rules):
    for regex, replacement, _ in rules:
        line = regex.sub(lambda _m, r=replacement: r, line)
    return line


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dry-run", action="store_true", help="print the changes, write nothing")
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if any file would change")
    parser.add_argument("--map", default=None, help="rule file (default: docs/.citation_map.tsv)")
    parser.add_argument("--quiet-residual", action="store_true",
                        help="do not list the remaining mentions after the rewrite")
    args = parser.parse_args()

    root = repo_root()
    rules = load_rules(args.map or os.path.join(root, "docs", ".citation_map.tsv"))
    write = not (args.dry_run or args.check)

    changed_files = 0
    changed_lines = 0
    skipped_test_names = []
    residual = []
    for rel in tracked_files(root):
        if rel in EXCLUDED:
            continue
        path = os.path.join(root, rel)
        if not os.path.isfile(path) or os.path.islink(path):
            continue
        text = read_text(path)
        if text is None:
            continue
        lines = text.splitlines(True)  # keeps each line's own ending
        new_lines = []
        edits = []
        for number, line in enumerate(lines, 1):
            if TEST_NAME_LINE.match(line):
                new = line
                if rewrite_line(line, rules) != line:
                    skipped_test_names.append("%s:%d: %s" % (rel, number, line.strip()))
            else:
                new = rewrite_line(line, rules)
            if new != line:
                edits.append((number, line, new))
            new_lines.append(new)
            if RESIDUAL.search(new) and not TEST_NAME_LINE.match(line):
                residual.append("%s:%d: %s" % (rel, number, new.strip()))
        if not edits:
            continue
        new_text = "".join(new_lines)
        if len(new_text.splitlines(True)) != len(lines) or new_text.count("\n") != text.count("\n"):
            sys.exit("rewrite_citations: %s would change its line count; nothing written for it" % rel)
        changed_files += 1
        changed_lines += len(edits)
        for number, old, new in edits:
            print("%s:%d:" % (rel, number))
            print("  - " + old.rstrip("\r\n"))
            print("  + " + new.rstrip("\r\n"))
        if write:
            mode = os.stat(path).st_mode
            tmp = path + ".rewrite_citations.tmp"
            with open(tmp, "wb") as f:
                f.write(new_text.encode("utf-8"))
            os.chmod(tmp, mode)
            os.replace(tmp, path)

    verb = "changed" if write else "would change"
    print("\n%s %d line(s) in %d file(s); line counts unchanged." % (verb, changed_lines, changed_files))
    if skipped_test_names:
        print("\nleft alone (Catch2 test / section names, which ctest registers by name):")
        for s in skipped_test_names:
            print("  " + s)
    if residual and not args.quiet_residual:
        print("\nstill mentioning ../shared or a foreign document name (check by hand):")
        for s in residual:
            print("  " + s)
    if args.check and changed_files:
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
