"""pythonfmu's export library for our FMUs: built from its own sources with our patches, or the released one.

Every FMU pythonfmu builds carries ``libpythonfmu-export.so`` (as ``binaries/linux64/<model>.so``): the
C++ layer between the host's FMI calls and the Python slave. ``export_library()`` says which one
``fmus/build.py`` puts into our FMUs:

- **built (patched 0.7.0)**: the sources of the pinned pythonfmu (``pythonfmu_export/upstream``, vendored
  unmodified: PyPI has none) with ``pythonfmu_export/*.patch`` applied, compiled against this
  interpreter's headers by the C++ compiler on PATH (``$CXX``, else ``c++``, else ``g++``). Two source
  files: one plain compiler invocation, no CMake. The same inputs give the same bytes (relative source
  paths, no debug info, a fixed ``-frandom-seed``), and the library is kept in a cache keyed by the
  sources, the patches, the flags, the compiler's ``--version`` and the Python headers: built once per
  machine, not per FMU.
- **released 0.7.0**: the binary of the installed pythonfmu wheel, where there is no compiler, no Python
  headers, the platform is not Linux x86-64, or the build failed. ``note`` says which. A failed build is
  remembered in the cache, so that runs do not retry it (delete the file the note names to retry).

The cache is ``$TELEOP_EXPORT_CACHE``, else ``~/.cache/teleop-cosim/pythonfmu-export``. It is apart from
the FMU cache (``$TELEOP_FMU_CACHE``, which the tests make fresh per session): the library depends on no
FMU source, and a compile takes half a minute.

Not bundled into the FMUs (``build.bundled_files``): it runs in the host that builds them.
"""
from __future__ import annotations

import fcntl
import hashlib
import os
import platform
import re
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from dataclasses import dataclass
from pathlib import Path

VENDOR = Path(__file__).resolve().parent / "pythonfmu_export"
UPSTREAM = VENDOR / "upstream"
PATCHES = ("percall.patch", "teardown.patch")
"""Applied in this order to ``upstream/`` (unified diffs, paths ``a/src/...``)."""
VERSION = "0.7.0"
"""The pythonfmu version the vendored sources are (pyproject.toml pins it)."""
SOURCES = ("src/pythonfmu/fmi2.cpp", "src/pythonfmu/PySlaveInstance.cpp")
FLAGS = ("-std=gnu++17", "-O3", "-DNDEBUG", "-fPIC", "-shared", "-frandom-seed=pythonfmu-export")
"""upstream's CMake Release build (C++17, -O3 -DNDEBUG, position-independent, not linked to libpython as on
Linux upstream), plus a fixed seed for the names GCC makes up."""
LIBRARY = "libpythonfmu-export.so"
MARKER = "documentation/pythonfmu-export.txt"
"""The entry in each of our FMUs that says which library it carries (its first line: the label)."""
BUILD_TIMEOUT = 900


@dataclass(frozen=True)
class ExportLibrary:
    """The export library our FMUs carry: ``label`` for summary.json, ``identity`` for the FMUs' digest."""

    label: str
    path: Path
    identity: str
    note: str

    @property
    def built(self) -> bool:
        return self.label.startswith("built")

    def marker(self) -> str:
        """The text of ``MARKER`` in an FMU that carries this library."""
        sha = hashlib.sha256(self.path.read_bytes()).hexdigest()
        return f"{self.label}\n{self.note}\nsha256 {sha}\n"


class PatchError(RuntimeError):
    """A patch does not apply to the vendored sources."""


_chosen: dict[tuple, ExportLibrary] = {}
"""(CXX, PATH, export cache) -> the library chosen: once per process for the same environment."""


def export_cache_root() -> Path:
    env = os.environ.get("TELEOP_EXPORT_CACHE")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "teleop-cosim" / "pythonfmu-export"


def export_library() -> ExportLibrary:
    """The library to put into our FMUs, building it (once per machine) when it can."""
    key = (os.environ.get("CXX"), os.environ.get("PATH"), str(export_cache_root()))
    if key not in _chosen:
        _chosen[key] = _choose()
    return _chosen[key]


def released_library(note: str = "") -> ExportLibrary:
    """The binary in the installed pythonfmu wheel (of its distribution, not whichever copy of the package
    this process imported: an FMU loaded here puts one without binaries first on sys.path)."""
    from importlib.metadata import distribution

    dist = distribution("pythonfmu")
    path = Path(dist.locate_file(f"pythonfmu/resources/binaries/linux64/{LIBRARY}"))
    sha = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else "missing"
    return ExportLibrary(f"released {dist.version}", path, f"released {dist.version} {sha}",
                         note or f"pythonfmu {dist.version}'s released binary")


def _choose() -> ExportLibrary:
    if sys.platform != "linux" or platform.machine() not in ("x86_64", "AMD64") or sys.maxsize < 2**32:
        return released_library(f"released binary: the build is made for Linux x86-64 only, not {sys.platform} "
                                f"{platform.machine()}")
    cxx, version = _compiler()         # version: its --version text, or why there is no compiler
    if cxx is None:
        return released_library(f"released binary: {version}")
    include = Path(sysconfig.get_paths()["include"])
    if not (include / "Python.h").is_file():
        return released_library(f"released binary: no Python headers ({include}/Python.h); install python3-dev")
    digest = _inputs_digest(cxx, version, include)
    folder = export_cache_root() / digest[:16]
    label = f"built (patched {VERSION})"
    note = f"built from pythonfmu {VERSION}'s sources with {', '.join(PATCHES)} by {version.splitlines()[0]}"
    library = folder / LIBRARY
    if not library.is_file():
        failed = _build_locked(cxx, include, folder)
        if failed:
            return released_library(f"released binary: building the patched library failed ({failed})")
    return ExportLibrary(label, library, f"built {digest}", note)


def _compiler() -> tuple[list[str] | None, str]:
    """The C++ compiler command and its ``--version`` text, or None and why there is none."""
    named = os.environ.get("CXX")
    if named:
        cxx = shlex.split(named)
    else:
        found = shutil.which("c++") or shutil.which("g++")
        if found is None:
            return None, "no C++ compiler (c++ or g++ on PATH, or $CXX)"
        cxx = [found]
    try:
        proc = subprocess.run([*cxx, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as e:
        return None, f"the C++ compiler {' '.join(cxx)} does not run ({e})"
    if proc.returncode != 0 or not proc.stdout.strip():
        return None, f"the C++ compiler {' '.join(cxx)} does not answer --version (exit {proc.returncode})"
    return cxx, proc.stdout.strip()


def _inputs_digest(cxx: list[str], version: str, include: Path) -> str:
    """sha256 of everything that goes into the built library."""
    h = hashlib.sha256(f"{version}\n{FLAGS}\n{SOURCES}\n{sys.version}\n{include}\n".encode())
    for path in [Path(__file__).resolve(), *sorted(p for p in UPSTREAM.rglob("*") if p.is_file()),
                 *(VENDOR / p for p in PATCHES)]:
        h.update(path.relative_to(VENDOR.parent).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    for header in ("Python.h", "patchlevel.h", "pyconfig.h"):
        if (include / header).is_file():
            h.update((include / header).read_bytes())
    return h.hexdigest()


def _build_locked(cxx: list[str], include: Path, folder: Path) -> str | None:
    """Build into ``folder`` unless another process did meanwhile; None, or why it failed."""
    folder.mkdir(parents=True, exist_ok=True)
    failed = folder / "build-failed.txt"
    with open(folder / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)           # pool workers that build at once: one compiles
        if (folder / LIBRARY).is_file():
            return None
        if failed.is_file():
            return f"see {failed}; delete it to try again"
        why = _build(cxx, include, folder)
        if why is not None:
            failed.write_text(why + "\n", encoding="utf-8")
            return f"{why.splitlines()[0]}; see {failed}"
    return None


def _build(cxx: list[str], include: Path, folder: Path) -> str | None:
    with tempfile.TemporaryDirectory(prefix="build-", dir=folder) as tmp:
        work = Path(tmp)
        shutil.copytree(UPSTREAM / "src", work / "src")
        try:
            for name in PATCHES:
                apply_patch(work, (VENDOR / name).read_text(encoding="utf-8"))
        except PatchError as e:
            return f"{e}"
        cmd = [*cxx, *FLAGS, f"-ffile-prefix-map={work}=.", f"-I{include}", "-Isrc", *SOURCES, "-o", LIBRARY]
        try:
            proc = subprocess.run(cmd, cwd=work, capture_output=True, text=True, timeout=BUILD_TIMEOUT)
        except (OSError, subprocess.TimeoutExpired) as e:
            return f"{shlex.join(cmd)}: {e}"
        if proc.returncode != 0:
            return f"{shlex.join(cmd)} exited {proc.returncode}:\n{proc.stderr[-4000:]}"
        part = folder / f".{LIBRARY}.{os.getpid()}.part"
        shutil.copyfile(work / LIBRARY, part)
        os.chmod(part, 0o755)
        os.replace(part, folder / LIBRARY)
    return None


_HUNK = re.compile(r"^@@ -(\d+)(?:,\d+)? \+\d+(?:,\d+)? @@")


def apply_patch(root: Path, patch: str) -> None:
    """Apply a unified diff (``a/...``/``b/...`` paths) under ``root``, in pure Python: a user's machine
    need not have patch(1) or git. Each hunk's old lines must be found whole, after the previous hunk's;
    PatchError otherwise."""
    files: dict[str, list[tuple[int, list[str], list[str]]]] = {}
    current = None
    lines = patch.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("+++ "):
            current = files.setdefault(line[4:].split("\t")[0].split("/", 1)[1], [])
        elif (m := _HUNK.match(line)) and current is not None:
            old, new = [], []
            for body in lines[i + 1:]:
                if body.startswith(("@@", "--- ", "+++ ")):
                    break
                if body.startswith("\\"):
                    continue
                if body[:1] in (" ", "-", ""):
                    old.append(body[1:])
                if body[:1] in (" ", "+", ""):
                    new.append(body[1:])
            current.append((int(m.group(1)), old, new))
    for name, hunks in files.items():
        path = root / name
        text = path.read_text(encoding="utf-8").splitlines()
        cursor = 0
        for start, old, new in hunks:
            at = _find(text, old, cursor)
            if at is None:
                raise PatchError(f"{name}: the hunk of line {start} in the patch does not apply")
            text[at:at + len(old)] = new
            cursor = at + len(new)
        path.write_text("\n".join(text) + "\n", encoding="utf-8")


def _find(text: list[str], block: list[str], start: int) -> int | None:
    """The first place at or after ``start`` (the end of the previous hunk) where ``block`` is."""
    for at in range(start, len(text) - len(block) + 1):
        if text[at:at + len(block)] == block:
            return at
    return None
