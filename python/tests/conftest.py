"""Shared fixtures: the repo's specs and artifacts compiled by the CLI."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SPECS = REPO / "specs"


def cli() -> str:
    """The safespec CLI: $SAFESPEC_BIN, else the workspace's debug build."""
    explicit = os.environ.get("SAFESPEC_BIN")
    if explicit:
        return explicit
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    for profile in ("debug", "release"):
        exe = target / profile / "safespec"
        if exe.exists():
            return str(exe)
    pytest.skip("no safespec CLI built (cargo build -p safespec, or set SAFESPEC_BIN)")
    raise AssertionError("unreachable")


@pytest.fixture(scope="session")
def artifacts(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """cliff_grid and egg_curling compiled by the CLI, freshly."""
    out = tmp_path_factory.mktemp("artifacts")
    paths = {}
    for name in ("cliff_grid", "egg_curling"):
        path = out / f"{name}.json"
        subprocess.run([cli(), "compile", str(SPECS / f"{name}.safe"), "-o", str(path)], check=True, capture_output=True)
        paths[name] = str(path)
    return paths
