"""safespec.check and the exceptions."""

from __future__ import annotations

from pathlib import Path

import pytest

import safespec
from conftest import SPECS


def test_check_good_spec_has_no_errors() -> None:
    diags = safespec.check(str(SPECS / "cliff_grid.safe"))
    assert [d for d in diags if d["severity"] == "error"] == []


def test_check_bad_spec_reports_code_and_place(tmp_path: Path) -> None:
    bad = tmp_path / "bad.safe"
    bad.write_text("spec bad\nstate x: int in [0, 3] init 0\naction a\ntransitions {\n  [a] true -> (x' = y)\n}\nunsafe u: x == 3\n")
    diags = safespec.check(str(bad))
    errors = [d for d in diags if d["severity"] == "error"]
    assert errors, diags
    d = errors[0]
    assert d["code"].startswith("safespec::E")
    assert d["file"] == str(bad)
    assert d["line"] == 5
    assert d["column"] >= 1
    assert set(d) >= {"code", "message", "file", "line", "column", "severity"}


def test_unreadable_spec_raises_spec_error(tmp_path: Path) -> None:
    with pytest.raises(safespec.SpecError) as e:
        safespec.check(str(tmp_path / "missing.safe"))
    assert e.value.code == "safespec::E0501"
    assert e.value.file == str(tmp_path / "missing.safe")
    assert isinstance(e.value, safespec.SafespecError)


def test_discrete_model_of_bad_spec_raises_with_location(tmp_path: Path) -> None:
    bad = tmp_path / "bad.safe"
    bad.write_text("spec bad\nstate x: int in [0, 3] init 0\naction a\ntransitions {\n  [a] true -> (x' = y)\n}\nunsafe u: x == 3\n")
    with pytest.raises(safespec.SpecError) as e:
        safespec.DiscreteModel.load(str(bad))
    assert e.value.code.startswith("safespec::E")
    assert e.value.line == 5
    assert e.value.column is not None


def test_broken_artifact_raises_artifact_error(tmp_path: Path) -> None:
    bad = tmp_path / "a.json"
    bad.write_text("{ not json")
    with pytest.raises(safespec.ArtifactError) as e:
        safespec.Runtime.load(str(bad))
    assert e.value.code == "safespec::A0001"
    assert e.value.line == 1
    assert e.value.file == str(bad)


def test_tampered_artifact_is_refused(artifacts: dict, tmp_path: Path) -> None:
    text = Path(artifacts["cliff_grid"]).read_text()
    tampered = tmp_path / "t.json"
    tampered.write_text(text.replace('"bound": 0.01', '"bound": 0.5', 1))
    with pytest.raises(safespec.ArtifactError) as e:
        safespec.Runtime.load(str(tampered))
    assert e.value.code.startswith("safespec::A")


def test_spec_reports_equal_the_cli_json(tmp_path: Path) -> None:
    import json
    import subprocess

    from conftest import cli

    path = str(SPECS / "cliff_grid.safe")
    spec = safespec.Spec.load(path)
    assert spec.is_discrete
    for method, cmd in ((spec.verify, "verify"), (spec.classes, "classes")):
        ours = method()
        run = subprocess.run([cli(), cmd, path, "--format", "json"], capture_output=True, text=True)
        theirs = json.loads(run.stdout)
        # Timing fields differ run to run; everything else is deterministic.
        for d in (ours, theirs):
            for k in [k for k in d if "time" in k or k.endswith("_ms") or k.endswith("_s")]:
                d.pop(k)
        assert ours == theirs, cmd


def test_continuous_classes_equal_the_cli_json() -> None:
    import json
    import subprocess

    from conftest import cli

    path = str(SPECS / "braking_cart.safe")
    ours = safespec.Spec.load(path).classes(cells=16)
    run = subprocess.run([cli(), "classes", path, "--cells", "16", "--format", "json"], capture_output=True, text=True)
    assert run.returncode in (0, 1), run.stderr
    theirs = json.loads(run.stdout)
    for d in (ours, theirs):
        for k in [k for k in d if "time" in k or k.endswith("_ms") or k.endswith("_s")]:
            d.pop(k)
    assert ours == theirs
    with pytest.raises(ValueError):
        safespec.Spec.load(path).classes(bound=0.1)
