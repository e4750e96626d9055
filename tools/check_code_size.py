#!/usr/bin/env python3
"""Fails when a function is longer than --max-function lines or a source file longer than
--max-file lines in the project's modules (tests/ aside). A brace-matching scan of C++, not a
parser: a function is a brace block whose head (the text since the last ';', '{' or '}')
looks like a signature; its length runs from the head's first line to the closing brace.

Usage: check_code_size.py ROOT [--max-function 80] [--max-file 600]
"""
import argparse
import pathlib
import re
import sys

MODULES = ["common", "sph", "energy", "optim", "scenes", "solvers", "app"]
CONTROL = re.compile(r"^\s*(if|for|while|switch|catch|do|else|try)\b")
AGGREGATE = re.compile(r"\b(class|struct|union|enum|namespace)\b")


def strip(text):
    """Blanks comments, string and character literals (keeps newlines and offsets)."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i)); i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j])); i = j
        elif c in "\"'":
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if text[j] == "\\" else 1
            out.append(c + " " * (j - i - 1) + c); i = j + 1
        elif c == "#":  # preprocessor line
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i)); i = j
        else:
            out.append(c); i += 1
    return "".join(out)


def functions(text):
    """Yields (name, first line, last line) of every function body in text."""
    code = strip(text)
    stack, head_start = [], 0
    for pos, c in enumerate(code):
        if c == "{":
            head = code[head_start:pos]
            inside_function = any(kind == "function" for kind, _, _ in stack)
            kind = "other"
            if not inside_function:
                if AGGREGATE.search(head) and "(" not in head.split("{")[0].split("=")[0]:
                    kind = "aggregate"
                elif ")" in head and not CONTROL.match(head) and not head.rstrip().endswith("="):
                    kind = "function"
            first = text.count("\n", 0, head_start + len(head) - len(head.lstrip())) + 1
            name = re.sub(r"\s+", " ", head.split("(")[0].strip())[-60:]
            stack.append((kind, first, name))
            head_start = pos + 1
        elif c == "}":
            if stack:
                kind, first, name = stack.pop()
                if kind == "function":
                    yield name, first, text.count("\n", 0, pos) + 1
            head_start = pos + 1
        elif c == ";":
            head_start = pos + 1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("root")
    ap.add_argument("--max-function", type=int, default=80)
    ap.add_argument("--max-file", type=int, default=600)
    args = ap.parse_args()
    root = pathlib.Path(args.root)
    problems = []
    for module in MODULES:
        for path in sorted((root / module).rglob("*")):
            if path.suffix not in (".cpp", ".hpp", ".h", ".cc"):
                continue
            text = path.read_text(encoding="utf-8", errors="replace")
            rel = path.relative_to(root)
            lines = text.count("\n") + (0 if text.endswith("\n") else 1)
            if lines > args.max_file:
                problems.append(f"{rel}: {lines} lines (limit {args.max_file})")
            for name, first, last in functions(text):
                length = last - first + 1
                if length > args.max_function:
                    problems.append(f"{rel}:{first}: '{name}' is {length} lines (limit {args.max_function})")
    for p in problems:
        print(p)
    print(f"code size: {len(problems)} problem(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
