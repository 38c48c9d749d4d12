#!/usr/bin/env python3
"""Lines per C++ function body, longest first.

    scripts/function_lengths.py sim/src                 # every function, longest first
    scripts/function_lengths.py sim/src --over 80       # only those over 80 lines (exit 1 if any)
    scripts/function_lengths.py a.cpp b.cpp --top 10

A function is a brace block opened at namespace or class scope after a parameter list
(`...) {`, `...) const {`, `...) : member(x) {`, `-> T {`); its length counts from the
line of its signature's name to its closing brace, both included. Lambdas and local
classes count as part of the function that holds them. Comments, strings and character
literals are blanked before the braces are counted, so braces in them do not count.
A lexical measure, not a parser: macros that open a block are counted as what they look like.
"""
import argparse
import pathlib
import re
import sys

SOURCE_SUFFIXES = {".cpp", ".cc", ".hpp", ".h"}
NOT_FUNCTIONS = re.compile(r"\b(namespace|class|struct|union|enum)\b[^()]*$")
CONTROL = re.compile(r"^\s*(if|for|while|switch|catch|do|else)\b")


def blank_comments_and_strings(text: str) -> str:
    """The text with comments, string and character literals replaced by spaces (newlines kept)."""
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
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        elif c == 'R' and text.startswith('R"', i) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            open_paren = text.find("(", i + 2)
            delimiter = text[i + 2:open_paren]
            end = text.find(")" + delimiter + '"', open_paren)
            j = n if end < 0 else end + len(delimiter) + 2
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        elif c in "\"'":
            # A digit separator (1'000) is not a character literal.
            if c == "'" and i > 0 and text[i - 1].isalnum() and i + 1 < n and text[i + 1].isalnum():
                out.append(" ")
                i += 1
                continue
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if text[j] == "\\" else 1
            j = min(j + 1, n)
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        else:
            out.append(c)
            i += 1
    return "".join(out)


def function_name(signature: str) -> str:
    """The name before the parameter list of a signature ('A::b' of 'int A::b(int x) const')."""
    depth = 0
    for k, ch in enumerate(signature):
        if ch == "(":
            head = signature[:k].rstrip()
            match = re.search(r"([~\w:]+(?:operator\s*\S+?)?)$", head)
            return match.group(1) if match else head.split()[-1] if head.split() else "?"
        if ch == "<":
            depth += 1
    return "?"


def looks_like_function(signature: str) -> bool:
    s = " ".join(signature.split())
    if not s or "(" not in s or NOT_FUNCTIONS.search(s) or CONTROL.match(s):
        return False
    if s.endswith("="):  # an initializer: T x = {
        return False
    # The parameter list's closing parenthesis, then qualifiers, a trailing return type or
    # a constructor's member initializers.
    return re.search(r"\)\s*(const|noexcept|override|final|mutable|&|&&|->[^{;]*|:.*|\s)*$", s) is not None


def functions(path: pathlib.Path):
    text = blank_comments_and_strings(path.read_text(encoding="utf-8", errors="replace"))
    stack = []  # per open brace: True when it is (inside) a function body
    start = 0  # where the text since the last ; { } begins
    line_of = [0]
    for ch in text:
        line_of.append(line_of[-1] + (ch == "\n"))
    opened = []  # (signature start line, name) per open function brace
    for i, ch in enumerate(text):
        if ch == "{":
            in_function = bool(stack) and stack[-1]
            signature = text[start:i]
            if not in_function and looks_like_function(signature):
                stripped = len(signature) - len(signature.lstrip())
                opened.append((line_of[start + stripped] + 1, function_name(signature.strip()), len(stack)))
                stack.append(True)
            else:
                stack.append(in_function)
            start = i + 1
        elif ch == "}":
            if stack:
                stack.pop()
            if opened and opened[-1][2] == len(stack):
                first, name, _ = opened.pop()
                last = line_of[i] + 1
                yield name, first, last - first + 1
            start = i + 1
        elif ch == ";":
            start = i + 1
        elif ch == "#" and (i == 0 or text[i - 1] == "\n"):
            # A preprocessor line is not part of the next signature.
            end = text.find("\n", i)
            start = len(text) if end < 0 else end + 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("paths", nargs="+", help="files or directories (searched for .cpp/.hpp)")
    parser.add_argument("--over", type=int, default=0, help="list only functions longer than this; exit 1 if any")
    parser.add_argument("--top", type=int, default=0, help="list only the longest N")
    args = parser.parse_args()
    files = []
    for p in map(pathlib.Path, args.paths):
        files += sorted(f for f in p.rglob("*") if f.suffix in SOURCE_SUFFIXES) if p.is_dir() else [p]
    rows = [(length, f"{f}:{first}", name) for f in files for name, first, length in functions(f)]
    rows.sort(key=lambda r: (-r[0], r[1]))
    if args.over:
        rows = [r for r in rows if r[0] > args.over]
    if args.top:
        rows = rows[: args.top]
    for length, where, name in rows:
        print(f"{length:5d}  {where}  {name}")
    return 1 if args.over and rows else 0


if __name__ == "__main__":
    sys.exit(main())
