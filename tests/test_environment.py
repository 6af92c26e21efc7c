"""The test lane has every distribution the set-up installs (``pip install -e ".[blender,dev]"``).

Test modules skip on a missing import (``pytest.importorskip``) so that a partial checkout can still run
the rest; this test makes such a gap fail instead of shrinking the suite silently (a clone's .venv once
lacked dask, distributed and psutil and the job-fault tests skipped without a word).
"""

from __future__ import annotations

import tomllib
from importlib import metadata
from pathlib import Path

from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parents[1]
EXTRAS = ("blender", "dev")


def _required() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    texts = list(project["dependencies"])
    for extra in EXTRAS:
        texts += project["optional-dependencies"][extra]
    return [r for r in map(Requirement, texts) if r.marker is None or r.marker.evaluate()]


def test_every_required_distribution_is_installed_at_a_version_it_allows() -> None:
    required = _required()
    assert len(required) >= 20, [r.name for r in required]
    missing, wrong = [], []
    for req in required:
        try:
            version = metadata.version(req.name)
        except metadata.PackageNotFoundError:
            missing.append(req.name)
            continue
        if not req.specifier.contains(version, prereleases=True):
            wrong.append(f"{req.name} {version} not {req.specifier}")
    assert not missing, f"not installed (run scripts/setup_env.sh): {missing}"
    assert not wrong, wrong


def test_the_modules_the_tests_import_or_skip_are_importable() -> None:
    """The modules behind ``importorskip`` in tests/ (bpy, av, psutil, rosbags) and the job engine."""
    import importlib.util

    for name in ("bpy", "av", "psutil", "rosbags", "dask", "distributed", "ortools"):
        assert importlib.util.find_spec(name) is not None, name
