#!/usr/bin/env python3
"""The repository's house rules, checked on the files git tracks (a ctest test runs this):

- it stands alone: no file points at a folder beside the checkout or at a work
  tracker ("issue N", "§N");
- the README stays a user's page (at most 300 lines) and starts with the two commands;
- apps/ stays a thin command layer (at most 4000 lines) and nothing outside apps/ and tests/
  includes an apps/ header;
- no library or command function is over 200 lines and at most 5 are over 150
  (tools/function_lengths.py measures them).

Prints each broken rule with the place that breaks it; exits 1 if any.
"""
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))
import function_lengths  # noqa: E402

FORBIDDEN = re.compile(r"\.\./shared|[Ii]ssue [0-9]+|§ ?[0-9]")
README_MAX_LINES = 300
APPS_MAX_LINES = 4000
FUNCTION_MAX_LINES = 200
FUNCTIONS_OVER_150_MAX = 5


def tracked(*patterns):
    out = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z", *patterns], check=True,
                         capture_output=True).stdout.decode()
    return [f for f in out.split("\0") if f]


def text(path):
    data = (ROOT / path).read_bytes()
    if b"\0" in data[:8192]:
        return None  # binary (images)
    return data.decode("utf-8", errors="replace")


def main():
    broken = []
    for path in tracked():
        content = text(path)
        if content is None:
            continue
        for number, line in enumerate(content.splitlines(), 1):
            if FORBIDDEN.search(line):
                broken.append(f"{path}:{number}: points outside the repository: {line.strip()}")

    readme = text("README.md").splitlines()
    if len(readme) > README_MAX_LINES:
        broken.append(f"README.md: {len(readme)} lines, more than {README_MAX_LINES}")
    fences = [i for i, line in enumerate(readme) if line.startswith("```")]
    if len(fences) < 2 or len([l for l in readme[fences[0] + 1:fences[1]] if l.strip()]) != 2:
        broken.append("README.md: does not start with one block of exactly two commands")

    apps = [p for p in tracked("apps/*.cc", "apps/*.h")]
    apps_lines = sum(len(text(p).splitlines()) for p in apps)
    if apps_lines > APPS_MAX_LINES:
        broken.append(f"apps/: {apps_lines} lines of code, more than {APPS_MAX_LINES}")
    include = re.compile(r'^\s*#\s*include\s+"apps/')
    for path in tracked("*.cc", "*.h"):
        if path.split("/")[0] in ("apps", "tests"):
            continue
        for number, line in enumerate(text(path).splitlines(), 1):
            if include.match(line):
                broken.append(f"{path}:{number}: includes an apps/ header outside apps/ and tests/")

    sources = [str(ROOT / p) for p in tracked("*.cc")
               if p.split("/")[0] in function_lengths.LIBRARY_DIRS]
    found = sorted((d for f in sources for d in function_lengths.definitions(f)), reverse=True)
    for length, path, line, name in found:
        if length > FUNCTION_MAX_LINES:
            broken.append(f"{path}:{line}: {name} is {length} lines, more than "
                          f"{FUNCTION_MAX_LINES}")
    over_150 = [d for d in found if d[0] > 150]
    if len(over_150) > FUNCTIONS_OVER_150_MAX:
        broken.append(f"{len(over_150)} functions over 150 lines, more than "
                      f"{FUNCTIONS_OVER_150_MAX}: " +
                      ", ".join(f"{name} ({length})" for length, _, _, name in over_150))

    for b in broken:
        print(b)
    print(f"house rules: {len(broken)} broken; README {len(readme)} lines, apps/ {apps_lines} "
          f"lines, longest function {found[0][0] if found else 0} lines, "
          f"{len(over_150)} over 150")
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
