"""Shared fixtures: the repository's scenarios and the `podsearch` CLI built by cargo."""

import os
import pathlib
import shutil
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
PAPER = REPO / "large-scenarios" / "paper-30x30.toml"
ROOM = REPO / "large-scenarios" / "room-64.toml"


def _cli_path():
    env = os.environ.get("PODSEARCH_BIN")
    if env:
        return pathlib.Path(env)
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return target / "release" / "podsearch"


@pytest.fixture(scope="session")
def cli():
    """A function running the release `podsearch` binary (`cargo build --release`).

    Outside CI (``CI`` unset) a missing binary skips the test; in CI it fails it.
    """
    exe = _cli_path()
    if not exe.exists():
        msg = f"{exe} not built (cargo build --release; or set PODSEARCH_BIN)"
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)

    def run(*args, check=True):
        p = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True)
        if check and p.returncode != 0:
            raise AssertionError(f"podsearch {' '.join(map(str, args))} failed:\n{p.stderr}")
        return p

    return run


@pytest.fixture(autouse=True)
def _runtime_dir(tmp_path_factory, monkeypatch):
    # lavapipe prints a warning per device without a runtime dir.
    if not os.environ.get("XDG_RUNTIME_DIR"):
        d = tmp_path_factory.mktemp("xdg")
        os.chmod(d, 0o700)
        monkeypatch.setenv("XDG_RUNTIME_DIR", str(d))
