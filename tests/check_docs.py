#!/usr/bin/env python3
"""One fact, one place (issue 37): checks the project's Markdown files.

Fails (exit 1) when
  - a run of MIN_LINES or more identical non-blank lines of one docs/ or README Markdown file
    stands again in another (a section said twice: one home per fact, the other place links to
    it), or
  - a relative link [text](path), [text](path#anchor) or [text](#anchor) in a Markdown file
    points to a file that does not exist or to a heading that the target file does not have
    (GitHub's anchors), or
  - a reference written as this project writes them, in any tracked text file (Markdown,
    sources, comments): a repository path to a Markdown file (docs/REGIMES.md), optionally
    followed by the quoted start of a heading (docs/REGIMES.md, "Stiff particles"), names a
    file that does not exist or a heading that the file does not have.

Usage: check_docs.py REPO_ROOT [--min-lines N]
The files are the tracked ones (git ls-files), less generated output and vendored code.
"""
import argparse
import os
import re
import subprocess
import sys
from collections import defaultdict

# generated or third-party Markdown: not ours to keep in one place
EXCLUDED = re.compile(r"(^|/)(node_modules|vendor)/|^tests/peer/reference/|^examples/.*/(out|report)/")
# the Markdown that holds the project's facts: docs/ and every README
DOCS = re.compile(r"^docs/.*\.md$|(^|/)README\.md$")
# what may hold a plain-text reference to a Markdown file
TEXT = re.compile(r"\.(md|cpp|hpp|h|py|sh|cmake|mjs|js|sql)$|(^|/)CMakeLists\.txt$")
# a repository path to a Markdown file, then optionally the quoted start of a heading
REFERENCE = re.compile(r"(?<![\w./<>{}$\\-])((?:[\w.-]+/)*[\w.-]+\.md)\b"
                       r"(?:(?:(?:[,:]\s*|\s+)\(?\s*|\()[\"“]([^\"”]+)[\"”])?")
LINK = re.compile(r"(?<!!)\[([^\]]*)\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^\s*(```|~~~)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
LEAD_IN = re.compile(r"^\s*[-*]\s+\*\*(.+?)\*\*")



def inside(path):
    # only the repository's own files count: a path that leaves it (a sibling folder) exists on a
    # developer's machine and in CI but not in a user's clone
    return os.path.realpath(path).startswith(os.path.realpath(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))) + os.sep)

def tracked_files(root):
    try:
        out = subprocess.run(["git", "-C", root, "ls-files"], check=True,
                             capture_output=True, text=True).stdout.split("\n")
        files = [f for f in out if f]
    except (OSError, subprocess.CalledProcessError):  # not a checkout: walk the tree
        files = []
        for d, dirs, names in os.walk(root):
            dirs[:] = [x for x in dirs if not x.startswith((".", "build"))]
            files += [os.path.relpath(os.path.join(d, n), root) for n in names]
    return sorted(f for f in files
                  if not EXCLUDED.search(f) and os.path.isfile(os.path.join(root, f)))


def prose_lines(text):
    """(line number, line) outside fenced code blocks."""
    inside = False
    for number, line in enumerate(text.split("\n"), 1):
        if FENCE.match(line):
            inside = not inside
            continue
        if not inside:
            yield number, line


def headings(text, lead_ins=False):
    """The headings' text, as written (links reduced to their text); with lead_ins, also the bold
    start of a list item (`- **A refactor of the engine**: ...`), which a reference may name."""
    for _, line in prose_lines(text):
        m = HEADING.match(line)
        if m:
            yield re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", m.group(2)).strip()
        elif lead_ins and (m := LEAD_IN.match(line)):
            yield m.group(1)


def plain(title):
    """A heading or a quoted heading compared as words: no emphasis marks, code ticks or case."""
    return " ".join(re.sub(r"[*_`]", "", title).lower().split())


def anchors(text):
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to hyphens, -1, -2 for
    repeats."""
    seen = defaultdict(int)
    out = set()
    for title in headings(text):
        slug = re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")
        out.add(slug if seen[slug] == 0 else f"{slug}-{seen[slug]}")
        seen[slug] += 1
    return out


def check_links(root, files, texts):
    problems = []
    anchor_cache = {}
    for f in files:
        for number, line in prose_lines(texts[f]):
            line = re.sub(r"`[^`]*`", "", line)  # code spans are not links
            for m in LINK.finditer(line):
                target = m.group(2)
                if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # http:, mailto:, ...
                    continue
                path, _, anchor = target.partition("#")
                full = os.path.normpath(os.path.join(root, os.path.dirname(f), path)) if path \
                    else os.path.join(root, f)
                if not os.path.exists(full):
                    problems.append(f"{f}:{number}: link to a missing file: {target}")
                    continue
                if anchor and full.endswith(".md"):
                    if full not in anchor_cache:
                        with open(full, encoding="utf-8") as fh:
                            anchor_cache[full] = anchors(fh.read())
                    if anchor.lower() not in anchor_cache[full]:
                        problems.append(f"{f}:{number}: link to a missing heading: {target}")
    return problems


def check_references(root, files, texts):
    problems = []
    top = set(os.listdir(root))
    for f in files:
        lines = texts[f].split("\n")
        for i, line in enumerate(lines):
            # a quoted heading may run on to the next line (of a comment)
            following = re.sub(r"^\s*(//+|#+|\*)?\s*", "", lines[i + 1]) if i + 1 < len(lines) else ""
            joined = line + " " + following
            for m in REFERENCE.finditer(joined):
                if m.start() >= len(line):
                    break
                path, quoted = m.group(1), m.group(2)
                if "/" not in path and path != "README.md":
                    continue  # a bare file name (an output file, report.md): not a reference
                full = next((c for c in (os.path.join(root, path),
                                         os.path.join(root, os.path.dirname(f), path))
                             if os.path.isfile(c) and inside(c)), None)
                if full is None:
                    if path.split("/")[0] not in top or path.startswith(".."):
                        continue  # not a repository path (OUT/summary.md, a sibling folder)
                    problems.append(f"{f}:{i + 1}: reference to a missing file: {path}")
                    continue
                if quoted:
                    with open(full, encoding="utf-8") as fh:
                        titles = [plain(t) for t in headings(fh.read(), lead_ins=True)]
                    if not any(t.startswith(plain(quoted)) for t in titles):
                        problems.append(f"{f}:{i + 1}: reference to a missing heading: "
                                        f"{path} \"{quoted}\"")
    return problems


def check_repeats(files, texts, min_lines):
    # every window of min_lines consecutive non-blank lines, by its text
    windows = defaultdict(list)
    lines_of = {}
    for f in files:
        lines = [(n, l.strip()) for n, l in enumerate(texts[f].split("\n"), 1) if l.strip()]
        lines_of[f] = lines
        for i in range(len(lines) - min_lines + 1):
            key = "\n".join(l for _, l in lines[i:i + min_lines])
            windows[key].append((f, i))
    # each pair of files: the shared windows merged into runs
    shared = defaultdict(set)
    for places in windows.values():
        for a in places:
            for b in places:
                if a[0] < b[0]:
                    shared[(a[0], b[0])].add((a[1], b[1]))
    problems = []
    for (fa, fb), starts in sorted(shared.items()):
        taken = set()
        for ia, ib in sorted(starts):
            if (ia, ib) in taken:
                continue
            length = min_lines
            while (ia + length - min_lines + 1, ib + length - min_lines + 1) in starts:
                taken.add((ia + length - min_lines + 1, ib + length - min_lines + 1))
                length += 1
            la, lb = lines_of[fa], lines_of[fb]
            problems.append(
                f"{fa}:{la[ia][0]}-{la[ia + length - 1][0]} repeats {fb}:{lb[ib][0]}-"
                f"{lb[ib + length - 1][0]} ({length} non-blank lines): one home, the other links")
    return problems


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("root")
    parser.add_argument("--min-lines", type=int, default=5)
    args = parser.parse_args()
    root = os.path.abspath(args.root)
    files = [f for f in tracked_files(root) if TEXT.search(f)]
    texts = {}
    for f in files:
        with open(os.path.join(root, f), encoding="utf-8", errors="replace") as fh:
            texts[f] = fh.read()
    markdown = [f for f in files if f.endswith(".md")]
    problems = (check_repeats([f for f in markdown if DOCS.search(f)], texts, args.min_lines)
                + check_links(root, markdown, texts) + check_references(root, files, texts))
    for p in problems:
        print(p)
    print(f"{len(markdown)} Markdown files, {len(files)} files read, {len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
