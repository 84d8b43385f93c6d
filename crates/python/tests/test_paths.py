"""Scene paths: the README's one-liner works from any working folder (`tddob.scene` resolves
the repository's scenes), and other relative paths stay the working folder's."""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys

import pytest

import tddob
from conftest import PAPER, ROOT

README = ROOT / "crates" / "python" / "README.md"


def one_liner():
    lines = [l for l in README.read_text().splitlines() if l.startswith('python -c "import tddob;')]
    assert len(lines) == 1, lines
    return shlex.split(lines[0])[2]


def test_the_readmes_one_liner_runs_from_another_folder(tmp_path):
    p = subprocess.run([sys.executable, "-W", "ignore", "-c", one_liner()], cwd=tmp_path,
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    printed = json.loads(p.stdout.replace("'", '"').replace("None", "null"))
    assert printed["rms_error"] > 0
    assert list(tmp_path.iterdir()) == []  # nothing written where it ran


def test_scene_is_the_repositorys_absolute_path():
    assert tddob.REPOSITORY == ROOT
    path = tddob.scene("paper/plant2-damped.toml")
    assert path.is_absolute() and path == PAPER.resolve()


def test_an_unknown_scene_names_the_folder_searched():
    with pytest.raises(ValueError, match=r"^scene: 'paper/none\.toml': no such scene in .*scenes$"):
        tddob.scene("paper/none.toml")


@pytest.mark.parametrize("name", ["../README.md", "/etc/passwd", "paper/../../README.md", "..", str(PAPER)])
def test_a_scene_name_that_leaves_the_scenes_folder_is_refused(name):
    with pytest.raises(ValueError, match=rf"^scene: {re.escape(repr(name))}: names a file outside .*scenes; "):
        tddob.scene(name)


def test_a_scene_name_may_step_up_inside_the_folder():
    assert tddob.scene("arms/../paper/plant2-damped.toml") == PAPER.resolve()


def test_a_relative_scene_path_is_the_working_folders(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(tddob.SceneError, match="scenes/paper/plant2-damped.toml"):
        tddob.run("scenes/paper/plant2-damped.toml")
    monkeypatch.chdir(ROOT)
    assert len(tddob.run("scenes/paper/plant2-damped.toml")) == 1000
