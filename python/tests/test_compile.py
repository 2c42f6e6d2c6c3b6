"""Spec.compile against the CLI's `compile --format json`, and signed artifacts."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

import safespec
from conftest import SPECS, cli


def cli_compile(spec: str, out: Path, *extra: str) -> dict:
    run = subprocess.run([cli(), "compile", spec, "--out", str(out), "--format", "json", *extra], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


@pytest.mark.parametrize("name,extra", [("cliff_grid", ()), ("cliff_grid", ("--bound", "0.2")), ("egg_curling", ("--cells", "32"))])
def test_compile_equals_the_cli(tmp_path: Path, name: str, extra: tuple) -> None:
    spec = str(SPECS / f"{name}.safe")
    theirs = cli_compile(spec, tmp_path / "cli.json", *extra)
    kwargs = {}
    if "--bound" in extra:
        kwargs["bound"] = float(extra[1])
    if "--cells" in extra:
        kwargs["cells"] = int(extra[1])
    ours = safespec.Spec.load(spec).compile(out=str(tmp_path / "py.json"), **kwargs)
    assert ours.pop("artifact") == str(tmp_path / "py.json")
    assert theirs.pop("artifact") == str(tmp_path / "cli.json")
    assert ours == theirs
    # Same input, same artifact: byte for byte.
    assert (tmp_path / "py.json").read_bytes() == (tmp_path / "cli.json").read_bytes()
    # Without out=, the text comes back and loads.
    mem = safespec.Spec.load(spec).compile(**kwargs)
    assert mem["artifact"] is None
    rt = safespec.Runtime.from_text(mem.pop("artifact_text"))
    assert rt.content_sha256 == theirs["content_sha256"]
    mem.pop("artifact")
    assert mem == theirs


def test_compile_observations_narrow_like_the_cli(tmp_path: Path) -> None:
    # egg_curling with observed pushes at the true friction p = 2: x' = x - max(0, ln(2 u)).
    obs = tmp_path / "obs.csv"
    rows = ["x,u,x_next"]
    for x, u in ((1.5, 3.0), (1.2, 5.0), (1.9, 1.0)):
        rows.append(f"{x},{u},{x - max(0.0, np.log(2 * u))}")
    obs.write_text("\n".join(rows) + "\n")
    spec = str(SPECS / "egg_curling.safe")
    run = subprocess.run([cli(), "compile", spec, "--observations", str(obs), "--cells", "16", "--out", str(tmp_path / "c.json"), "--format", "json"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    theirs = json.loads(run.stdout)
    assert "plausible p in [1.98" in theirs["summary"], "the observations narrowed the box"
    ours = safespec.Spec.load(spec).compile(str(obs), out=str(tmp_path / "p.json"), cells=16)
    ours.pop("artifact"), theirs.pop("artifact")
    assert ours == theirs
    assert (tmp_path / "p.json").read_bytes() == (tmp_path / "c.json").read_bytes()


UNAVOIDABLE = """spec coin
state s: {ready, won, lost} init ready
action flip
transitions {
  [flip] s == ready -> 0.5: (s' = won) + 0.5: (s' = lost)
  [] s != ready -> true
}
unsafe lost_it: s == lost
"""


def test_nothing_safe_raises(tmp_path: Path) -> None:
    spec = tmp_path / "coin.safe"
    spec.write_text(UNAVOIDABLE)
    run = subprocess.run([cli(), "compile", str(spec), "--bound", "0.1", "--out", str(tmp_path / "x.json")], capture_output=True, text=True)
    assert run.returncode == 1, run.stderr
    with pytest.raises(safespec.NothingSafeError) as e:
        safespec.Spec.load(str(spec)).compile(out=str(tmp_path / "y.json"), bound=0.1)
    assert "nothing safe to compile" in str(e.value)
    assert isinstance(e.value, safespec.SafespecError)
    assert not (tmp_path / "x.json").exists() and not (tmp_path / "y.json").exists()
    # With a bound the coin meets, both compile.
    assert safespec.Spec.load(str(spec)).compile(bound=0.6)["bound"]["value"] == 0.6


def test_compile_bad_options_raise() -> None:
    spec = safespec.Spec.load(str(SPECS / "cliff_grid.safe"))
    with pytest.raises(ValueError):
        spec.compile(table="forever")
    with pytest.raises(safespec.SpecError) as e:
        safespec.Spec.load(str(SPECS / "egg_curling.safe")).compile(str(SPECS / "missing.csv"))
    assert e.value.code == "safespec::E0501"


def keygen(d: Path) -> tuple:
    run = subprocess.run([cli(), "keygen", "--out", str(d)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    return str(d / "safespec.key"), str(d / "safespec.pub")


def test_signed_artifact_good_key_wrong_key_tampered(tmp_path: Path) -> None:
    spec = str(SPECS / "cliff_grid.safe")
    art = tmp_path / "a.json"
    safespec.Spec.load(spec).compile(out=str(art))
    key, pub = keygen(tmp_path / "keys")
    _, other_pub = keygen(tmp_path / "other")
    # Unsigned, with a trusted key: refused with the CLI's code for a missing signature.
    with pytest.raises(safespec.ArtifactError) as e:
        safespec.Runtime.load(str(art), trusted_key=pub)
    assert e.value.code == "safespec::E0513"
    run = subprocess.run([cli(), "verify", spec, "--artifact", str(art), "--sign", key], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    # The right key loads it, and it answers like the unsigned load.
    rt = safespec.Runtime.load(str(art), trusted_key=pub)
    plain = safespec.Runtime.load(str(art))
    states = np.array([[x, y] for x in range(6) for y in range(4)], dtype=np.float64)
    assert (rt.action_mask(states) == plain.action_mask(states)).all()
    # Another key: refused.
    with pytest.raises(safespec.ArtifactError) as e:
        safespec.Runtime.load(str(art), trusted_key=other_pub)
    assert e.value.code == "safespec::A0011"
    assert e.value.file == str(art)
    # One byte of the artifact changed (the signature is checked before anything is parsed).
    tampered = tmp_path / "t.json"
    data = bytearray(art.read_bytes())
    i = data.index(b'"bound"')
    data[i + 1] = ord("B")
    tampered.write_bytes(bytes(data))
    with pytest.raises(safespec.ArtifactError) as e:
        safespec.Runtime.load(str(tampered), trusted_key=pub, signature=str(art) + ".sig")
    assert e.value.code == "safespec::A0011"
    # A malformed public key.
    bad_pub = tmp_path / "bad.pub"
    bad_pub.write_text("not a key\n")
    with pytest.raises(safespec.ArtifactError) as e:
        safespec.Runtime.load(str(art), trusted_key=str(bad_pub))
    assert e.value.code == "safespec::A0010"
