"""All or nothing per command, file-system faults as one line, text that is never math, one-line warnings."""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from analysis_helpers import rect_ply, write_book
from plyteam.core.base import atomic
from plyteam.core.base.errors import OutputError
from plyteam.core.cli.main import main, quiet_warnings

ROOT = Path(__file__).resolve().parents[1]


def small_book(tmp_path: Path, pid: str = "A") -> Path:
    return write_book(
        tmp_path / "b", [rect_ply(pid, 1, 500, -200, 400, 300), rect_ply("B", 2, 1500, -200, 500, 300)]
    )


def one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_ids_that_look_like_math_text_are_plotted_as_text(tmp_path, capsys):
    book = small_book(tmp_path, r"$\frac{$")
    out, plots = tmp_path / "o" / "analysis.json", tmp_path / "o" / "plots"
    code = main(["analyze", str(book), "--out", str(out), "--plots", str(plots), "--quiet"])
    _o, err = capsys.readouterr()
    assert code == 0, err
    assert json.loads(out.read_text())["plies"][0]["id"] == r"$\frac{$"
    assert sorted(p.name for p in plots.iterdir()) == ["dag.png", "draped.png", "flat_patterns.png"]


def test_a_failing_plot_publishes_no_analysis_and_keeps_the_old_one(tmp_path, capsys):
    book = small_book(tmp_path)
    out = tmp_path / "o" / "analysis.json"
    out.parent.mkdir()
    out.write_text("previous\n")
    blocker = tmp_path / "o" / "plots"
    blocker.write_text("a file where the plots folder should be")
    code = main(["analyze", str(book), "--out", str(out), "--plots", str(blocker), "--quiet"])
    _o, err = capsys.readouterr()
    assert code == 2
    assert "cannot write" in one_line(err)
    assert out.read_text() == "previous\n"
    assert sorted(p.name for p in out.parent.iterdir()) == ["analysis.json", "plots"]  # no temporaries


def test_transaction_publishes_all_or_none(tmp_path):
    with atomic.transaction():
        atomic.write_text(tmp_path / "a.txt", "a")
        atomic.write_text(tmp_path / "b.txt", "b")
        assert not (tmp_path / "a.txt").exists()  # not before the whole command succeeded
    assert (tmp_path / "a.txt").read_text() == "a" and (tmp_path / "b.txt").read_text() == "b"
    with pytest.raises(RuntimeError), atomic.transaction():
        atomic.write_text(tmp_path / "a.txt", "new a")
        raise RuntimeError("a later step fails")
    assert (tmp_path / "a.txt").read_text() == "a"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]


@pytest.fixture
def readonly_dir(tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    (d / "analysis.json").write_text("previous\n")
    if os.geteuid() == 0:  # root ignores mode bits; the immutable attribute binds root too
        if shutil.which("chattr") is None or subprocess.run(["chattr", "+i", str(d)]).returncode != 0:
            pytest.skip("running as root without chattr +i: no way to make a read-only folder")
    else:
        d.chmod(0o555)
    yield d
    if os.geteuid() == 0:
        subprocess.run(["chattr", "-i", str(d)], check=True)
    else:
        d.chmod(0o755)


def test_read_only_output_folder_is_one_line_and_keeps_the_old_file(tmp_path, readonly_dir, capsys):
    code = main(
        ["analyze", str(small_book(tmp_path)), "--out", str(readonly_dir / "analysis.json"), "--quiet"]
    )
    _o, err = capsys.readouterr()
    assert code == 2
    line = one_line(err)
    assert f"cannot write {readonly_dir / 'analysis.json'}" in line
    assert (readonly_dir / "analysis.json").read_text() == "previous\n"
    assert [p.name for p in readonly_dir.iterdir()] == ["analysis.json"]


@pytest.mark.slow
def test_file_size_limit_is_one_line_exit_2_and_no_file(tmp_path):
    """EFBIG: with RLIMIT_FSIZE below the analysis' size the kernel refuses the write (SIGXFSZ ignored)."""
    book = small_book(tmp_path)
    out = tmp_path / "o" / "analysis.json"

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000))

    proc = subprocess.run(
        [sys.executable, "-m", "plyteam.core", "analyze", str(book), "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        preexec_fn=limit,
        cwd=ROOT.parent,
        timeout=300,
    )
    assert proc.returncode == 2, proc.stderr
    assert f"cannot write {out}: File too large" in one_line(proc.stderr)
    assert not out.parent.exists()  # not even the folder made for it


def test_output_error_is_a_plyteam_error(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="cannot write .*f/x.json"):
        atomic.write_json(tmp_path / "f" / "x.json", {})


def test_library_warnings_are_one_prefixed_line(capsys):
    with warnings.catch_warnings():
        quiet_warnings()
        warnings.warn("something\nover two lines", UserWarning, stacklevel=1)
        warnings.warn("invalid value encountered in divide", RuntimeWarning, stacklevel=1)
    err = capsys.readouterr().err
    assert err == "plyteam: warning: something over two lines\n"


def test_plan_whose_gantt_cannot_be_written_publishes_no_plan_nor_pddl(tmp_path, capsys):
    book = small_book(tmp_path)
    out, pddl = tmp_path / "o" / "plan.json", tmp_path / "o" / "pddl"
    (tmp_path / "blocker").write_text("a file, not a folder")
    code = main(
        [
            "plan",
            "--no-verify",
            "--no-workspace-model",
            str(book),
            "--approach",
            "traditional",
            "--out",
            str(out),
            "--pddl",
            str(pddl),
            "--gantt",
            str(tmp_path / "blocker" / "gantt.png"),
        ]
    )
    _o, err = capsys.readouterr()
    assert code == 2
    assert "cannot write" in one_line(err)
    assert not out.parent.exists()  # neither plan nor PDDL, nor the folder made for them
