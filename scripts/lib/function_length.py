#!/usr/bin/env python3
"""Lists the functions of common/ and services/ longer than a bound (docs/architecture.md, "Short
functions"; ctest style.function_length).

A function is a brace block at namespace or class scope whose head (the text since the previous
';', '{' or '}') has a parameter list and is not a control statement, an initialiser or a type.
Its length is the number of lines from its head's last line to its closing brace, lambdas and
nested blocks included. Comments, string and character literals and preprocessor lines are
skipped first, so a brace in them counts for nothing.

Usage: function_length.py [--max N] [--list K] [ROOT]   (default: 120, ROOT = the repository)
Exit 0 when no function is longer than N, 1 with each one named (file:line, lines, head).
"""
import argparse
import re
import sys
from pathlib import Path

NOT_A_FUNCTION = re.compile(r"^\s*(if|for|while|switch|catch|do|else|return|namespace|struct|class|union|enum)\b")
GENERATED = ("/generated/", "/gen/")


def strip(text):
    """The source with comments, literals and preprocessor lines blanked (newlines kept)."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i) or (c == "#" and (i == 0 or text[i - 1] == "\n")):
            j = text.find("\n", i)
            j = n if j < 0 else j
            while c == "#" and j < n and text[j - 1] == "\\":  # a continued macro
                j = text.find("\n", j + 1)
                j = n if j < 0 else j
            out.append("\n" * text.count("\n", i, j))  # its continued lines still count
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("\n" * text.count("\n", i, j))
            i = j
        elif text.startswith('R"', i):
            m = re.match(r'R"([^(\s]*)\(', text[i:])
            end = text.find(")" + m.group(1) + '"', i) if m else -1
            j = n if end < 0 else end + len(m.group(1)) + 2
            out.append('""' + "\n" * text.count("\n", i, j))
            i = j
        elif c == '"' or (c == "'" and not (i > 0 and text[i - 1].isalnum())):  # 1'000 is a number
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if text[j] == "\\" else 1
            out.append(c + c)
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def functions(text):
    """(first line, last line, head) of each outermost function body in `text`."""
    src = strip(text)
    found, stack, head_start, line = [], [], 0, 1
    for i, c in enumerate(src):
        if c == "\n":
            line += 1
        elif c in ";{}":
            if c == "{":
                head = " ".join(src[head_start:i].split())
                in_function = any(kind == "function" for kind, _, _ in stack)
                is_function = (not in_function and "(" in head and ")" in head and not NOT_A_FUNCTION.match(head)
                               and not re.search(r"=$|\]\s*\(", head))  # no initialiser, no lambda
                stack.append(("function" if is_function else "block", line, head))
            elif c == "}" and stack:
                kind, first, head = stack.pop()
                if kind == "function":
                    found.append((first, line, head))
            head_start = i + 1
    return found


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root", nargs="?", default=str(Path(__file__).resolve().parents[2]))
    ap.add_argument("--max", type=int, default=120, help="longest allowed function [lines]")
    ap.add_argument("--list", type=int, default=0, help="also list the K longest functions")
    a = ap.parse_args()
    root = Path(a.root)
    rows = []
    for top in ("common", "services"):
        for p in sorted((root / top).rglob("*")):
            if p.suffix not in (".cpp", ".hpp") or any(g in str(p) for g in GENERATED):
                continue
            for first, last, head in functions(p.read_text(errors="replace")):
                rows.append((last - first + 1, f"{p.relative_to(root)}:{first}", head[-100:]))
    rows.sort(reverse=True)
    for n, where, head in rows[:a.list]:
        print(f"{n:5d}  {where}  {head}")
    long = [r for r in rows if r[0] > a.max]
    for n, where, head in long:
        print(f"function_length: {where}: {n} lines (at most {a.max}): {head}")
    print(f"function_length: {len(rows)} functions in common/ and services/, the longest {rows[0][0] if rows else 0} "
          f"lines; {len(long)} over {a.max}")
    return 1 if long else 0


if __name__ == "__main__":
    sys.exit(main())
