"""Build the Blender extension .zips, one per desktop platform: ``make extension``.

1. Stage the add-on (``__init__.py``, ``blender_manifest.toml``, ``core/``, ``plyteam_addon/``,
   ``ui/``, optionally ``samples/``) into ``build/extension/``.
2. Bundle the Python dependencies Blender lacks as wheels: the closure of ``[project] dependencies``
   minus numpy, which Blender ships and is built against (anything else Blender happens to ship too,
   e.g. requests, is bundled anyway: extension wheels come after Blender's own modules on
   ``sys.path``, so Blender's copy wins where it has one). For every supported Blender line (its Python: 3.13 for Blender 5.3, 3.11 for 4.5 LTS, pinned by
   ``constraints.txt`` and ``constraints-lts.txt``) and every platform (linux-x64, windows-x64,
   macos-arm64, macos-x64) one wheel per package is fetched with ``pip download --only-binary=:all:
   --no-deps`` into ``build/wheels/`` (a second run reuses them) and listed in the staged manifest.
   Blender installs only the wheels that match its own Python and platform.
3. Build ``dist/<id>-<version>-<platform>.zip`` with the extension CLI's ``--split-platforms`` and
   validate each zip with the extension CLI of this environment's bpy (and of the other lane's, when
   its venv exists: ``--validate-with``).

Exit code 2 with one line on stderr when a step fails (no network, a wheel missing for a platform).
"""

from __future__ import annotations

import argparse
import importlib.metadata as md
import re
import shutil
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.tags import Tag, compatible_tags, cpython_tags, mac_platforms
from packaging.utils import parse_wheel_filename

ROOT = Path(__file__).resolve().parent.parent
STAGED = (
    "__init__.py",
    "blender_manifest.toml",
    "core",
    "plyteam_addon",
    "ui",
)
OPTIONAL = ("samples",)
#: what every Blender build ships and its Python modules are compiled against: never bundled
BLENDER_OWN = frozenset({"bpy", "numpy"})
IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.pyo", ".*")


@dataclass(frozen=True)
class PythonLine:
    """The Python of one supported Blender line and the pins resolved with its bpy."""

    version: tuple[int, int]
    blender: str
    constraints: Path

    @property
    def abi(self) -> str:
        return f"cp{self.version[0]}{self.version[1]}"


@dataclass(frozen=True)
class Platform:
    """A Blender platform name and the wheel platform tags that run there, preferred first."""

    blender: str
    tags: tuple[str, ...]


PYTHONS = (
    PythonLine((3, 13), "5.3", ROOT / "constraints.txt"),
    PythonLine((3, 11), "4.5 LTS", ROOT / "constraints-lts.txt"),
)
#: Blender's Linux builds need glibc >= 2.28; macOS builds run on macOS 11 and newer
PLATFORMS = (
    Platform(
        "linux-x64",
        tuple(f"manylinux_2_{m}_x86_64" for m in range(28, 4, -1))
        + ("manylinux2014_x86_64", "manylinux2010_x86_64", "manylinux1_x86_64"),
    ),
    Platform("windows-x64", ("win_amd64",)),
    # pip and packaging expand each macOS tag to the older releases and universal2 builds it runs
    Platform("macos-arm64", tuple(f"macosx_{v}_0_arm64" for v in range(11, 15))),
    Platform("macos-x64", tuple(f"macosx_{v}_0_x86_64" for v in range(11, 15))),
)
PLATFORM_BY_NAME = {p.blender: p for p in PLATFORMS}


class BuildError(Exception):
    pass


def canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _requirements(dist: str) -> list[Requirement]:
    """Run-time requirements of an installed distribution (extras off, markers for this target)."""
    env = default_environment() | {"extra": ""}
    try:
        reqs = md.requires(dist) or []
    except md.PackageNotFoundError:
        raise BuildError(f"{dist} is not installed in {sys.prefix}: run `make setup` first") from None
    out = []
    for text in reqs:
        req = Requirement(text)
        if req.marker is None or req.marker.evaluate(env):
            out.append(req)
    return out


def closure(roots: list[str]) -> set[str]:
    """Canonical names of ``roots`` and everything they need at run time."""
    seen: set[str] = set()
    todo = [canonical(r) for r in roots]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        todo.extend(canonical(r.name) for r in _requirements(name))
    return seen


#: environment markers of each Blender platform (PEP 508 names)
MARKERS = {
    "linux-x64": {"sys_platform": "linux", "platform_system": "Linux", "platform_machine": "x86_64"},
    "windows-x64": {"sys_platform": "win32", "platform_system": "Windows", "platform_machine": "AMD64"},
    "macos-arm64": {"sys_platform": "darwin", "platform_system": "Darwin", "platform_machine": "arm64"},
    "macos-x64": {"sys_platform": "darwin", "platform_system": "Darwin", "platform_machine": "x86_64"},
}


def target_environment(line: PythonLine, platform: Platform) -> dict[str, str]:
    """The marker environment of ``line``'s CPython on ``platform`` (where the wheels will run)."""
    version = "{}.{}".format(*line.version)
    os_name = "nt" if platform.blender.startswith("windows") else "posix"
    return (
        default_environment()
        | MARKERS[platform.blender]
        | {
            "python_version": version,
            "python_full_version": f"{version}.0",
            "implementation_name": "cpython",
            "platform_python_implementation": "CPython",
            "os_name": os_name,
            "extra": "",
        }
    )


def project_roots(env: dict[str, str] | None = None) -> tuple[list[str], list[str]]:
    """The project's dependencies for a target: (those the build's own Python has too, those only the
    target has). A dependency whose marker excludes the build's Python (e.g. up-lpg, Linux wheels up to
    Python 3.12 only) is not installed here, so its own requirements cannot be read; it must have none
    (checked from its wheel when it is fetched)."""
    here = default_environment() | {"extra": ""}
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    both, only_target = [], []
    for text in project["dependencies"]:
        req = Requirement(text)
        if req.marker is not None and not req.marker.evaluate(env or here):
            continue
        (both if req.marker is None or req.marker.evaluate(here) else only_target).append(req.name)
    return both, only_target


def pins(line: PythonLine) -> dict[str, str]:
    out = {}
    for text in line.constraints.read_text(encoding="utf-8").splitlines():
        text = text.split("#", 1)[0].strip()
        if "==" in text:
            name, version = text.split("==", 1)
            out[canonical(name)] = version.strip()
    return out


def requirements(line: PythonLine, platform: Platform | None = None) -> list[tuple[str, str]]:
    """(name, version) of every wheel to bundle for one Python line on ``platform`` (default: Linux),
    sorted by name."""
    both, only_target = project_roots(target_environment(line, platform or PLATFORM_BY_NAME["linux-x64"]))
    wanted = (closure(both) | {canonical(n) for n in only_target}) - BLENDER_OWN
    pinned = pins(line)
    missing = sorted(wanted - pinned.keys())
    if missing:
        raise BuildError(f"{line.constraints.name} pins no version of {', '.join(missing)}")
    return sorted((name, pinned[name]) for name in wanted)


def supported_tags(line: PythonLine, platform: Platform) -> set[Tag]:
    """Every wheel tag a CPython of ``line`` accepts on ``platform``."""
    tags = [t for tag in platform.tags for t in _expanded(tag)]
    return set(cpython_tags(line.version, [line.abi], tags)) | set(
        compatible_tags(line.version, line.abi, tags)
    )


def _expanded(tag: str) -> list[str]:
    """A macOS tag with every older release and fat build it covers (as pip accepts them); others as is."""
    m = re.fullmatch(r"macosx_(\d+)_(\d+)_(\w+)", tag)
    return list(mac_platforms((int(m[1]), int(m[2])), m[3])) if m else [tag]


def _matching(cache: Path, name: str, version: str, tags: set[Tag]) -> list[Path]:
    out = []
    for p in cache.glob("*.whl"):
        dist, ver, _, wheel_tags = parse_wheel_filename(p.name)
        if canonical(dist) == name and str(ver) == version and wheel_tags & tags:
            out.append(p)
    return sorted(out)


def _pip_download(
    specs: list[str], cache: Path, line: PythonLine, platform: Platform
) -> subprocess.CompletedProcess:
    """``pip download`` of ``specs`` (``name==version``) for ``line`` on ``platform``, no dependencies."""
    cmd = [
        sys.executable,
        "-m",
        "pip",
        "download",
        "--only-binary=:all:",
        "--no-deps",
        "--python-version",
        "{}.{}".format(*line.version),
        "--implementation",
        "cp",
        "--abi",
        line.abi,
        "--abi",
        "abi3",
        "--abi",
        "none",
        *(a for t in platform.tags for a in ("--platform", t)),
        "--dest",
        str(cache),
        "--disable-pip-version-check",
        "-q",
        *specs,
    ]
    return subprocess.run(cmd, capture_output=True, text=True)


def fetch_wheels(
    reqs: list[tuple[str, str]], cache: Path, line: PythonLine, platform: Platform, *, quiet: bool = False
) -> list[Path]:
    """One wheel per requirement for ``line`` on ``platform`` in ``cache``, downloading what is missing.

    The missing wheels are fetched in one ``pip download`` (a pip start costs about 1.5 s, a fresh
    cache misses about 30 wheels a Python); only when that fails are they fetched one by one, so the
    error names the requirement that has no wheel."""
    cache.mkdir(parents=True, exist_ok=True)
    tags = supported_tags(line, platform)
    missing = [(n, v) for n, v in reqs if not _matching(cache, n, v, tags)]
    if len(missing) > 1:
        if not quiet:
            print(f"  downloading {len(missing)} wheels ({line.abi}, {platform.blender})", flush=True)
        _pip_download([f"{n}=={v}" for n, v in missing], cache, line, platform)
    out = []
    for name, version in reqs:
        have = _matching(cache, name, version, tags)
        if not have:
            if not quiet:
                print(f"  downloading {name}=={version} ({line.abi}, {platform.blender})", flush=True)
            run = _pip_download([f"{name}=={version}"], cache, line, platform)
            if run.returncode != 0:
                last = (run.stderr.strip().splitlines() or ["pip failed"])[-1]
                raise BuildError(
                    f"cannot download a {line.abi} {platform.blender} wheel of {name}=={version}: {last}"
                )
            have = _matching(cache, name, version, tags)
            if not have:
                raise BuildError(
                    f"pip reported success but no {line.abi} {platform.blender} wheel of "
                    f"{name}=={version} is in {cache}"
                )
        out.append(have[0])
    _, only_target = project_roots(target_environment(line, platform))
    for wheel in out:
        if canonical(parse_wheel_filename(wheel.name)[0]) in {canonical(n) for n in only_target}:
            needs = _wheel_requirements(wheel)
            if needs:
                raise BuildError(
                    f"{wheel.name} needs {', '.join(needs)}, which cannot be resolved from this Python "
                    "(the package is not installed here)"
                )
    return out


def _wheel_requirements(wheel: Path) -> list[str]:
    """``Requires-Dist`` of a wheel, read from its METADATA (extras-only ones left out)."""
    import zipfile

    with zipfile.ZipFile(wheel) as z:
        meta = next(n for n in z.namelist() if n.endswith(".dist-info/METADATA"))
        lines = z.read(meta).decode("utf-8", "replace").splitlines()
    reqs = [Requirement(ln.split(":", 1)[1].strip()) for ln in lines if ln.startswith("Requires-Dist:")]
    return [r.name for r in reqs if r.marker is None or "extra" not in str(r.marker)]


def staged_manifest(text: str, wheels: list[str], platforms: list[str]) -> str:
    """The manifest with ``platforms`` and ``wheels`` added as top-level keys (before the first table)."""
    lines = text.splitlines()
    at = next((i for i, line in enumerate(lines) if line.lstrip().startswith("[")), len(lines))
    while at > 0 and lines[at - 1].lstrip().startswith("#"):  # keep a table's comment above it
        at -= 1
    body = ",\n".join(f'    "./wheels/{w}"' for w in wheels)
    listed = ", ".join(f'"{p}"' for p in platforms)
    added = [f"platforms = [{listed}]", "wheels = [", body, "]", ""]
    return "\n".join(lines[:at] + added + lines[at:]) + "\n"


def stage(target: Path, wheels: list[Path], platforms: list[str], *, samples: bool) -> None:
    if target.exists():
        shutil.rmtree(target)
    target.mkdir(parents=True)
    for name in STAGED + (OPTIONAL if samples else ()):
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, target / name, ignore=IGNORE)
        elif src.is_file():
            shutil.copy2(src, target / name)
        elif name not in OPTIONAL:
            raise BuildError(f"{src}: missing, cannot stage the extension")
    (target / "wheels").mkdir()
    for wheel in wheels:
        shutil.copy2(wheel, target / "wheels" / wheel.name)
    manifest = (ROOT / "blender_manifest.toml").read_text(encoding="utf-8")
    (target / "blender_manifest.toml").write_text(
        staged_manifest(manifest, [w.name for w in wheels], platforms), encoding="utf-8"
    )


def extension_cli(site: Path | None = None) -> Path:
    """The extension CLI inside a bpy wheel: this environment's, or the one under ``site``."""
    if site is None:
        import bpy  # noqa: F401  (only to locate the wheel; nothing of Blender runs here)

        site = Path(md.distribution("bpy").locate_file(""))
    found = sorted(site.glob("bpy/*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        raise BuildError(
            f"the extension CLI (bl_pkg/cli/blender_ext.py) is not in the bpy wheel under {site}"
        )
    return found[-1]


def _cli(args: list[str], python: Path | None = None, cli: Path | None = None) -> str:
    run = subprocess.run(
        [str(python or sys.executable), str(cli or extension_cli()), *args], capture_output=True, text=True
    )
    if run.returncode != 0:
        msg = (run.stdout + run.stderr).strip().splitlines()
        raise BuildError(f"blender_ext {args[0]} failed: {msg[-1] if msg else run.returncode}")
    return run.stdout


def validators(venvs: list[Path]) -> list[tuple[Path, Path]]:
    """(python, extension CLI) of this environment and of each other venv given."""
    out = [(Path(sys.executable), extension_cli())]
    for venv in venvs:
        python = venv / "bin" / "python"
        found = sorted(venv.glob("lib/python3.*/site-packages"))
        if not python.exists() or not found:
            raise BuildError(f"{venv}: not a virtual environment with bpy (run `make setup-lts`)")
        out.append((python, extension_cli(found[0])))
    return out


def build(
    *,
    out_dir: Path,
    build_dir: Path,
    samples: bool,
    platforms: list[str] | None = None,
    validate_with: list[Path] = (),
    quiet: bool = False,
) -> list[Path]:
    """Stage, bundle, build one zip per platform and validate each; returns the .zip paths."""
    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text(encoding="utf-8"))
    names = platforms or [p.blender for p in PLATFORMS]
    unknown = [n for n in names if n not in PLATFORM_BY_NAME]
    if unknown:
        raise BuildError(f"unknown platform {unknown[0]} (known: {', '.join(PLATFORM_BY_NAME)})")
    wheels: dict[str, Path] = {}
    for line in PYTHONS:
        for name in names:
            reqs = requirements(line, PLATFORM_BY_NAME[name])
            if not quiet:
                print(
                    f"{name}, Python {line.version[0]}.{line.version[1]} (Blender {line.blender}): "
                    f"{len(reqs)} wheels",
                    flush=True,
                )
            for w in fetch_wheels(reqs, build_dir / "wheels", line, PLATFORM_BY_NAME[name], quiet=quiet):
                wheels[w.name] = w
    staging = build_dir / "extension"
    stage(staging, sorted(wheels.values()), names, samples=samples)
    checkers = validators(list(validate_with))
    out_dir.mkdir(parents=True, exist_ok=True)
    parts = build_dir / "zips"
    if parts.exists():
        shutil.rmtree(parts)
    parts.mkdir(parents=True)
    _cli(["build", "--source-dir", str(staging), "--output-dir", str(parts), "--split-platforms"])
    built = {
        p.blender: parts / f"{manifest['id']}-{manifest['version']}-{p.blender.replace('-', '_')}.zip"
        for p in PLATFORMS
        if p.blender in names
    }
    for name, path in built.items():
        if not path.is_file():
            raise BuildError(f"the extension CLI wrote no zip for {name} (expected {path.name})")
        for python, cli in checkers:
            _cli(["validate", str(path)], python, cli)
    out = []
    for name, path in built.items():  # published only once every zip validated
        target = out_dir / f"{manifest['id']}-{manifest['version']}-{name}.zip"
        shutil.move(path, target)
        out.append(target)
    shutil.rmtree(parts)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out-dir", type=Path, default=ROOT / "dist", help="where the .zips go (dist/)")
    parser.add_argument(
        "--build-dir", type=Path, default=ROOT / "build", help="staging and wheel cache (build/)"
    )
    parser.add_argument(
        "--platform",
        action="append",
        choices=list(PLATFORM_BY_NAME),
        help="build only this platform (repeatable; default: all)",
    )
    parser.add_argument(
        "--validate-with",
        action="append",
        type=Path,
        default=[],
        metavar="VENV",
        help="also validate with the extension CLI of the bpy in this venv (e.g. .venv-lts)",
    )
    parser.add_argument("--no-samples", action="store_true", help="leave samples/ out of the package")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    try:
        zips = build(
            out_dir=args.out_dir,
            build_dir=args.build_dir,
            samples=not args.no_samples,
            platforms=args.platform,
            validate_with=args.validate_with,
            quiet=args.quiet,
        )
    except BuildError as exc:
        print(f"build_extension: error: {exc}", file=sys.stderr)
        return 2
    for path in zips:
        print(f"extension {path} ({path.stat().st_size / 2**20:.1f} MiB), validated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
