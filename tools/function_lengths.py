"""The length in lines of every function defined in C++ sources (src_fix/ by default).

A brace-matching scan: comments, string and character literals are blanked
(newlines kept), then every brace that opens at namespace or class level after
a header holding a parenthesis (and no '=' outside parentheses, which would
make it an initializer) opens a function; its length runs from the header's
first line to the closing brace. Lambdas and local classes count inside their
function.

    python tools/function_lengths.py [--over N] [FILE_OR_DIR ...]

prints "lines  file:line  name", longest first; with --over N only those longer
than N lines, and exit status 1 if there is one.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

SCOPE = re.compile(r"\b(namespace|class|struct|union|enum)\b")
# a (qualified, possibly templated) function name at the end of a header
NAME = re.compile(r"((?:[\w~]+(?:<[^<>()]*>)?\s*::\s*)*[\w~]+)\s*$")


def blank(text: str) -> str:
    """The text with comments and string/char literals replaced by spaces."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c in "\"'":
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if text[j] == "\\" else 1
            j = min(j + 1, n)
            out.append(" " * (j - i))
            i = j
        else:
            out.append(c)
            i += 1
    return "".join(out)


def outside_parens(header: str) -> str:
    depth, kept = 0, []
    for c in header:
        if c == "(":
            depth += 1
        elif c == ")":
            depth -= 1
        elif depth == 0:
            kept.append(c)
    return "".join(kept)


def functions(path: Path):
    """(name, first line, number of lines) of each function defined in path."""
    text = blank(path.read_text())
    stack = []  # per open brace: "scope", "function" or "block"
    header_start = 0  # offset where the text before the next brace begins
    found = []
    start_of = {}
    for k, c in enumerate(text):
        if c in ";":
            if not stack or stack[-1] == "scope":
                header_start = k + 1
        elif c == "{":
            in_scope = not stack or stack[-1] == "scope"
            header = text[header_start:k]
            kind = "block"
            if in_scope:
                flat = " ".join(header.split())
                if SCOPE.search(outside_parens(flat)) or "(" not in flat:
                    kind = "scope"    # a namespace, class, extern "C" or an initializer
                elif "=" not in outside_parens(flat).replace("==", ""):
                    kind = "function"
                    first = header_start + (len(header) - len(header.lstrip()))
                    m = NAME.search(flat.split("(")[0])
                    start_of[len(stack)] = (m.group(1).replace(" ", "") if m else "?",
                                            text.count("\n", 0, first) + 1)
            stack.append(kind)
            header_start = k + 1
        elif c == "}":
            kind = stack.pop() if stack else "block"
            if kind == "function":
                name, line = start_of.pop(len(stack))
                end = text.count("\n", 0, k) + 1
                found.append((name, line, end - line + 1))
            if not stack or stack[-1] == "scope":
                header_start = k + 1
    return found


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="*", default=["src_fix"])
    parser.add_argument("--over", type=int, default=0,
                        help="only functions longer than this; exit 1 if any")
    args = parser.parse_args(argv)
    files = []
    for p in map(Path, args.paths):
        if p.is_dir():
            files += sorted(q for q in p.rglob("*") if q.suffix in (".cpp", ".h", ".hpp", ".cc"))
        elif p.is_file():
            files.append(p)
        else:
            print(f"error: {p} is neither a file nor a folder", file=sys.stderr)
            return 2
    rows = [(n, f"{f}:{line}", name) for f in files for name, line, n in functions(f)]
    rows.sort(key=lambda r: -r[0])
    shown = [r for r in rows if r[0] > args.over]
    try:
        for n, where, name in shown:
            print(f"{n:6d}  {where}  {name}")
    except BrokenPipeError:  # the reader stopped (| head)
        sys.stdout = None
    return 1 if args.over and shown else 0


if __name__ == "__main__":
    sys.exit(main())
