#!/usr/bin/env python3
"""Lists the function definitions of the C++ sources given (or of the repository's libraries and
commands) with their length in lines, longest first.

A definition is what clang-format's Google style puts at column 0: a line that opens a body with
`{` and is not a namespace, class, struct, enum, union or initializer, closed by the first `}` at
column 0 after it. Lambdas and local classes count in the function around them. Lines are those
from the signature's first line to the closing brace.

Usage: function_lengths.py [--max N] [--max-over-150 K] [FILE...]
Exits 1 when a function is longer than --max or more than --max-over-150 exceed 150 lines.
"""
import argparse
import pathlib
import re
import subprocess
import sys

LIBRARY_DIRS = ["util", "imaging", "calibration", "tracking", "forces", "avalanche", "pipeline",
                "studies", "apps"]
NOT_A_FUNCTION = re.compile(r"^(namespace|class|struct|enum|union|extern|template\s*<[^>]*>\s*(class|struct))\b")


def definitions(path):
    lines = pathlib.Path(path).read_text(encoding="utf-8", errors="replace").splitlines()
    found = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line or line[0].isspace() or line.startswith(("#", "//", "}")) or \
                NOT_A_FUNCTION.match(line):
            i += 1
            continue
        # A declaration starting at column 0 runs on until a line ends with `{` or `;`.
        head = i
        while head < len(lines) and not lines[head].rstrip().endswith(("{", ";", "}")):
            head += 1
        if head >= len(lines):
            break
        signature = " ".join(l.strip() for l in lines[i:head + 1])
        if not lines[head].rstrip().endswith("{") or "(" not in signature or \
                "=" in signature.split("(")[0]:
            i = head + 1
            continue
        end = head + 1
        while end < len(lines) and not lines[end].startswith("}"):
            end += 1
        name = re.search(r"([\w:~<>]+)\s*\(", signature)
        found.append((end - i + 1, path, i + 1, name.group(1) if name else "?"))
        i = end + 1
    return found


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--max", type=int, default=0)
    parser.add_argument("--max-over-150", type=int, default=-1)
    parser.add_argument("--top", type=int, default=25)
    parser.add_argument("files", nargs="*")
    args = parser.parse_args()
    files = args.files
    if not files:
        root = pathlib.Path(__file__).resolve().parent.parent
        listed = subprocess.run(["git", "-C", str(root), "ls-files", "*.cc"], check=True,
                                capture_output=True, text=True).stdout.split()
        files = [str(root / f) for f in listed if f.split("/")[0] in LIBRARY_DIRS]
    found = sorted((d for f in files for d in definitions(f)), reverse=True)
    for length, path, line, name in found[:args.top]:
        print(f"{length:5d}  {name}  {path}:{line}")
    over_150 = sum(1 for d in found if d[0] > 150)
    print(f"{len(found)} functions; {over_150} over 150 lines; longest {found[0][0] if found else 0}")
    failed = (args.max and found and found[0][0] > args.max) or \
        (args.max_over_150 >= 0 and over_150 > args.max_over_150)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
