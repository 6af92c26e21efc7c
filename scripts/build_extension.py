"""Build the Blender extension .zip: ``make extension`` (``python scripts/build_extension.py``).

1. Stage the add-on (``__init__.py``, ``blender_manifest.toml``, ``core/``, ``plyteam_addon/``,
   ``operators/``, ``panels/``, optionally ``samples/``) into ``build/extension/``.
2. Bundle the Python dependencies Blender lacks as wheels: the closure of ``[project] dependencies``
   minus what Blender ships itself (the closure of the bpy wheel's own requirements: numpy, requests,
   ...), each pinned to ``constraints.txt`` or else to the version resolved in this environment, fetched
   with ``pip download --only-binary=:all: --no-deps`` for CPython 3.11 manylinux x86_64 into
   ``build/wheels/`` (a second run reuses them), and list them in the staged manifest.
3. Build ``dist/<id>-<version>.zip`` and validate it with the extension CLI of the bpy wheel.

Exit code 2 with one line on stderr when a step fails (no network, a wheel missing for the platform).
"""

from __future__ import annotations

import argparse
import importlib.metadata as md
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

from packaging.markers import default_environment
from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parent.parent
STAGED = ("__init__.py", "blender_manifest.toml", "core", "plyteam_addon", "operators", "panels")
OPTIONAL = ("samples",)
PYTHON = "3.11"
ABI = "cp311"
#: Blender's Linux builds need glibc >= 2.28; accept every manylinux wheel that runs there
PLATFORMS = [f"manylinux_2_{m}_x86_64" for m in range(28, 4, -1)] + [
    "manylinux2014_x86_64", "manylinux2010_x86_64", "manylinux1_x86_64"]
BLENDER_PLATFORM = "linux-x64"
IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.pyo", ".*")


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


def project_roots() -> list[str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    return [Requirement(r).name for r in project["dependencies"]]


def pins() -> dict[str, str]:
    out = {}
    for line in (ROOT / "constraints.txt").read_text(encoding="utf-8").splitlines():
        line = line.split("#", 1)[0].strip()
        if "==" in line:
            name, version = line.split("==", 1)
            out[canonical(name)] = version.strip()
    return out


def requirements() -> list[tuple[str, str]]:
    """(name, version) of every wheel to bundle, sorted by name."""
    bundled_with_blender = closure(["bpy"]) | {"bpy"}
    wanted = closure(project_roots()) - bundled_with_blender
    pinned = pins()
    return sorted((name, pinned.get(name) or md.version(name)) for name in wanted)


def _wheel_key(filename: str) -> tuple[str, str]:
    name, version = filename.split("-")[:2]
    return canonical(name), version


def fetch_wheels(reqs: list[tuple[str, str]], cache: Path, *, quiet: bool = False) -> list[Path]:
    """One wheel per requirement in ``cache``, downloading only what is not there yet."""
    cache.mkdir(parents=True, exist_ok=True)
    out = []
    for name, version in reqs:
        have = [p for p in cache.glob("*.whl") if _wheel_key(p.name) == (name, version)]
        if not have:
            cmd = [sys.executable, "-m", "pip", "download", "--only-binary=:all:", "--no-deps",
                   "--python-version", PYTHON, "--implementation", "cp", "--abi", ABI,
                   *(a for p in PLATFORMS for a in ("--platform", p)),
                   "--dest", str(cache), "--disable-pip-version-check", "-q", f"{name}=={version}"]
            if not quiet:
                print(f"  downloading {name}=={version}", flush=True)
            run = subprocess.run(cmd, capture_output=True, text=True)
            if run.returncode != 0:
                last = (run.stderr.strip().splitlines() or ["pip failed"])[-1]
                raise BuildError(f"cannot download a {ABI} manylinux x86_64 wheel of {name}=={version}: {last}")
            have = [p for p in cache.glob("*.whl") if _wheel_key(p.name) == (name, version)]
            if not have:
                raise BuildError(f"pip reported success but no wheel of {name}=={version} is in {cache}")
        out.append(sorted(have)[-1])
    return out


def staged_manifest(text: str, wheels: list[str]) -> str:
    """The manifest with ``platforms`` and ``wheels`` added as top-level keys (before the first table)."""
    lines = text.splitlines()
    at = next((i for i, line in enumerate(lines) if line.lstrip().startswith("[")), len(lines))
    while at > 0 and lines[at - 1].lstrip().startswith("#"):  # keep a table's comment above it
        at -= 1
    body = ",\n".join(f'    "./wheels/{w}"' for w in wheels)
    added = [f'platforms = ["{BLENDER_PLATFORM}"]', "wheels = [", body, "]", ""]
    return "\n".join(lines[:at] + added + lines[at:]) + "\n"


def stage(target: Path, wheels: list[Path], *, samples: bool) -> None:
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
    (target / "blender_manifest.toml").write_text(staged_manifest(manifest, [w.name for w in wheels]),
                                                  encoding="utf-8")


def extension_cli() -> Path:
    import bpy  # noqa: F401  (only to locate the wheel; nothing of Blender runs here)

    found = sorted(Path(md.distribution("bpy").locate_file("bpy")).glob(
        "*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        raise BuildError("the extension CLI (bl_pkg/cli/blender_ext.py) is not in the bpy wheel")
    return found[-1]


def _cli(args: list[str]) -> str:
    run = subprocess.run([sys.executable, str(extension_cli()), *args], capture_output=True, text=True)
    if run.returncode != 0:
        msg = (run.stdout + run.stderr).strip().splitlines()
        raise BuildError(f"blender_ext {args[0]} failed: {msg[-1] if msg else run.returncode}")
    return run.stdout


def build(*, out_dir: Path, build_dir: Path, samples: bool, quiet: bool = False) -> Path:
    """Stage, bundle, build and validate; returns the .zip path."""
    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text(encoding="utf-8"))
    reqs = requirements()
    if not quiet:
        print(f"bundling {len(reqs)} wheels: {', '.join(f'{n}=={v}' for n, v in reqs)}", flush=True)
    wheels = fetch_wheels(reqs, build_dir / "wheels", quiet=quiet)
    staging = build_dir / "extension"
    stage(staging, wheels, samples=samples)
    out_dir.mkdir(parents=True, exist_ok=True)
    zip_path = out_dir / f"{manifest['id']}-{manifest['version']}.zip"
    tmp = zip_path.with_name(f".{zip_path.name}.part.zip")
    tmp.unlink(missing_ok=True)
    try:
        _cli(["build", "--source-dir", str(staging), "--output-filepath", str(tmp)])
        _cli(["validate", str(tmp)])
        tmp.replace(zip_path)
    finally:
        tmp.unlink(missing_ok=True)
    return zip_path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out-dir", type=Path, default=ROOT / "dist", help="where the .zip goes (dist/)")
    parser.add_argument("--build-dir", type=Path, default=ROOT / "build",
                        help="staging and wheel cache (build/)")
    parser.add_argument("--no-samples", action="store_true", help="leave samples/ out of the package")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    try:
        zip_path = build(out_dir=args.out_dir, build_dir=args.build_dir, samples=not args.no_samples,
                         quiet=args.quiet)
    except BuildError as exc:
        print(f"build_extension: error: {exc}", file=sys.stderr)
        return 2
    size = zip_path.stat().st_size / 2**20
    print(f"extension {zip_path} ({size:.1f} MiB), validated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
