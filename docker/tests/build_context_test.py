"""Checks docker/Dockerfile against the repository without a Docker engine.

1. Every COPY source of the build context exists and is not excluded by
   docker/Dockerfile.dockerignore (so `docker build` cannot fail on a missing or ignored file).
2. The files the `build` stage copies form a complete Cargo workspace: `cargo metadata --locked`
   succeeds on exactly those files and every target's source file is among them, so a crate,
   bench or lock entry that the stage forgot shows here and not in the first real image build.

Run from anywhere: `python3 docker/tests/build_context_test.py` (prints "N passed, N failed,
N skipped"; a COPY of a build argument's default path that does not exist is skipped, loudly).
"""

import fnmatch
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DOCKERFILE = REPO / "docker" / "Dockerfile"
IGNORE_FILE = REPO / "docker" / "Dockerfile.dockerignore"


def instructions(text):
    """(stage name, instruction, arguments) per instruction, continuation lines joined."""
    logical = re.sub(r"\\\n", " ", text)
    stage, args_defaults = None, {}
    for line in logical.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        keyword, _, rest = line.partition(" ")
        keyword = keyword.upper()
        if keyword == "ARG" and "=" in rest:
            name, _, value = rest.partition("=")
            args_defaults[name.strip()] = value.strip()
        if keyword == "FROM":
            stage = rest.split(" AS ")[-1].strip() if " AS " in rest else rest
        raw = rest
        for name, value in args_defaults.items():
            rest = rest.replace("${" + name + "}", value).replace("$" + name, value)
        yield stage, keyword, rest, raw


def copies_from_context(text):
    """(stage, source, raw source) of every COPY source read from the build context (no --from);
    the raw source differs where a build ARG's default was substituted."""
    for stage, keyword, rest, raw in instructions(text):
        if keyword != "COPY" or "--from" in rest:
            continue
        paths = [word for word in rest.split() if not word.startswith("--")]
        raw_paths = [word for word in raw.split() if not word.startswith("--")]
        yield from ((stage, source, raw_source) for source, raw_source in zip(paths[:-1], raw_paths[:-1]))


def ignore_rules():
    rules = []
    for line in IGNORE_FILE.read_text().splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            rules.append((line.startswith("!"), line.lstrip("!").rstrip("/")))
    return rules


def is_ignored(relative, rules):
    """Docker's rule: the last pattern matching the path or one of its parents decides."""
    parts = relative.split("/")
    prefixes = ["/".join(parts[: i + 1]) for i in range(len(parts))]
    ignored = False
    for include, pattern in rules:
        if any(fnmatch.fnmatchcase(prefix, pattern) for prefix in prefixes):
            ignored = not include
    return ignored


def context_files(source, rules):
    """The files under `source` (relative to the repository) that the context keeps."""
    path = REPO / source
    files = [path] if path.is_file() else [p for p in path.rglob("*") if p.is_file()]
    return [f for f in files if not is_ignored(f.relative_to(REPO).as_posix(), rules)]


def main():
    text = DOCKERFILE.read_text()
    rules = ignore_rules()
    passed = failed = 0

    def check(name, ok, detail=""):
        nonlocal passed, failed
        if ok:
            passed += 1
            print(f"ok   {name}")
        else:
            failed += 1
            print(f"FAIL {name}{': ' + detail if detail else ''}")

    build_sources = []
    skipped = 0
    for stage, source, raw_source in copies_from_context(text):
        if not (REPO / source).exists() and source != raw_source:
            # A build argument's default (MODELS=server/models): a build can point it elsewhere.
            skipped += 1
            print(f"SKIP COPY {raw_source} ({stage}): its default {source} does not exist yet; "
                  f"the image builds only with --build-arg pointing at a models directory")
            continue
        kept = context_files(source, rules) if (REPO / source).exists() else []
        check(f"COPY {source} ({stage}) is in the build context", bool(kept),
              "missing" if not (REPO / source).exists() else "excluded by Dockerfile.dockerignore")
        if stage == "build":
            build_sources.extend(kept)

    with tempfile.TemporaryDirectory() as tmp:
        for file in build_sources:
            target = Path(tmp) / file.relative_to(REPO)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(file, target)
        result = subprocess.run(
            ["cargo", "metadata", "--locked", "--format-version", "1"],
            cwd=tmp, capture_output=True, text=True, timeout=120,
        )
        check("the build stage's files are a complete, locked workspace", result.returncode == 0,
              result.stderr.strip()[-800:])
        if result.returncode == 0:
            metadata = json.loads(result.stdout)
            members = set(metadata["workspace_members"])
            missing = [target["src_path"] for package in metadata["packages"] if package["id"] in members
                       for target in package["targets"] if not Path(target["src_path"]).exists()]
            check("every target of the workspace has its source in the build stage", not missing,
                  ", ".join(str(Path(m).relative_to(tmp)) for m in missing))

    print(f"build context: {passed} passed, {failed} failed, {skipped} skipped")
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
