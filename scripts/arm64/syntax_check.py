"""Compiles C++ files for aarch64 with -fsyntax-only, each with the flags the host build gives it.

The flags come from a host CMake configure's compile_commands.json: the compiler becomes
aarch64-linux-gnu-g++, the object and dependency outputs are dropped, and every include folder
that holds x86-64 configuration headers is swapped for its arm64 stand-in in scripts/arm64/include
(an x86-64 folder with no stand-in is an error: the check must not quietly read x86 headers).

    python3 scripts/arm64/syntax_check.py COMPILE_COMMANDS REPO [--skip-from JSON] [--jobs N]

Checks every git-tracked .cc file of REPO that has a compile command, except those listed in the
--skip-from compile_commands.json (the cross build's: files it compiled in full). A tracked .cc
file with no compile command (tests/cmake_consumer: a project of its own) gets DEFAULT_FLAGS.
Prints one line per failure with the compiler's first errors; exits 1 if any failed.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

CXX = "aarch64-linux-gnu-g++"
# Host include folders with x86-64 configuration headers -> the arm64 stand-ins.
STAND_INS = {
    "/usr/lib/x86_64-linux-gnu/glib-2.0/include": "glib-2.0",
}
# For files outside the host build: the repository as include root (as the installed package's
# include/omnipolar is), Eigen, C++20.
DEFAULT_FLAGS = ["-std=c++20", "-isystem", "/usr/include/eigen3"]
DROPPED_WITH_VALUE = {"-o", "-MF", "-MT", "-MQ"}
DROPPED = {"-c", "-MD", "-MMD"}


def arm64_command(entry: dict, stand_ins: Path) -> list[str]:
    args = entry["arguments"] if "arguments" in entry else shlex.split(entry["command"])
    while args and os.path.basename(args[0]) in ("ccache", "sccache"):
        args = args[1:]
    out = [CXX, "-fsyntax-only", f"-I{stand_ins}"]
    skip_next = False
    for i, arg in enumerate(args[1:], start=1):
        if skip_next:
            skip_next = False
            continue
        if arg in DROPPED_WITH_VALUE:
            skip_next = True
            continue
        if arg in DROPPED or arg == entry["file"]:
            continue
        if "x86_64-linux-gnu" in arg:
            # An include folder, as -I/path, -isystem/path or the value after -isystem.
            after_flag = args[i - 1] in ("-I", "-isystem")
            flag = "" if after_flag else next(f for f in ("-isystem", "-I") if arg.startswith(f))
            folder = arg[len(flag) :]
            if folder not in STAND_INS:
                raise SystemExit(f"{entry['file']}: no arm64 stand-in for {folder}")
            arg = flag + str(stand_ins / STAND_INS[folder])
        out.append(arg)
    if "x86_64-linux-gnu" in " ".join(out):
        raise SystemExit(f"{entry['file']}: an x86-64 path is left in {out}")
    return out + [entry["file"]]


def check(file: str, command: list[str], cwd: str) -> tuple[str, int, str]:
    result = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
    errors = [line for line in result.stderr.splitlines() if "error" in line]
    return file, result.returncode, "\n    ".join(errors[:6] or result.stderr.splitlines()[:6])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("compile_commands")
    parser.add_argument("repo")
    parser.add_argument("--skip-from", help="compile_commands.json of files already compiled")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    repo = Path(args.repo).resolve()
    stand_ins = repo / "scripts" / "arm64" / "include"
    tracked = subprocess.run(
        ["git", "ls-files", "*.cc"], cwd=repo, capture_output=True, text=True, check=True
    ).stdout.split()
    skip = set()
    if args.skip_from:
        for entry in json.loads(Path(args.skip_from).read_text()):
            skip.add(str(Path(entry["directory"], entry["file"]).resolve()))
    commands: dict[str, tuple[list[str], str]] = {}
    for entry in json.loads(Path(args.compile_commands).read_text()):
        file = str(Path(entry["directory"], entry["file"]).resolve())
        commands.setdefault(file, (arm64_command(entry, stand_ins), entry["directory"]))
    todo, defaulted, compiled = [], [], 0
    for name in tracked:
        file = str(repo / name)
        if file in skip:
            compiled += 1
            continue
        if file not in commands:
            defaulted.append(name)
            command = [CXX, "-fsyntax-only", f"-I{repo}", *DEFAULT_FLAGS, file]
            todo.append((name, command, str(repo)))
            continue
        todo.append((name, *commands[file]))
    failed = 0
    with concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs) as pool:
        for name, code, errors in pool.map(lambda t: check(*t), todo):
            if code != 0:
                failed += 1
                print(f"FAILED {name}\n    {errors}")
    print(
        f"syntax check for aarch64: {len(todo) - failed} passed, {failed} failed "
        f"({compiled} files compiled in full by the cross build; default flags for "
        f"{', '.join(defaulted) or 'none'})"
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
