"""Shared fixtures: the CLI built by `cargo test` (for Python-vs-CLI checks) and test scenes."""

from __future__ import annotations

import contextlib
import os
import shutil
import threading
import time
import subprocess
from pathlib import Path

import numpy as np
import pytest

import radiosity

ROOT = Path(__file__).resolve().parents[3]


def need(module: str):
    """Imports an optional test dependency: skipped where missing, but with RADIOSITY_TEST_ALL=1
    (as CI sets) a missing one fails, so no check is skipped unseen."""
    if os.environ.get("RADIOSITY_TEST_ALL") == "1":
        return __import__(module)
    return pytest.importorskip(module)


def _cli() -> Path:
    """The `radiosity` binary: $RADIOSITY_CLI, else the workspace's test-profile or release build
    (`cargo test --workspace` makes target/debug/radiosity first in the README's test command)."""
    given = os.environ.get("RADIOSITY_CLI")
    candidates = [Path(given)] if given else []
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    candidates += [target / "debug" / "radiosity", target / "release" / "radiosity"]
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return c
    found = shutil.which("radiosity")
    if found:
        return Path(found)
    raise RuntimeError(
        "the radiosity CLI was not found: run `cargo build -p radiosity-cli` or set RADIOSITY_CLI"
    )


@pytest.fixture(scope="session")
def cli():
    path = _cli()

    def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
        return subprocess.run([str(path), *args], cwd=cwd, capture_output=True, text=True, check=True)

    return run


@pytest.fixture(scope="session")
def cornell():
    """The built-in Cornell box solved with its own settings (what the CLI's `render` solves)."""
    return radiosity.load("cornell-box").solve()


def inward_box(size: float = 1.0, cells: int = 1):
    """A closed cube [0, size]³ of quads facing inward, each face cut into cells × cells quads:
    vertices (n, 3) and faces (m, 4), orientation checked against the centre."""
    vertices, faces = [], []
    centre = np.full(3, size / 2)
    t = np.linspace(0.0, size, cells + 1)
    for axis in range(3):
        a, b = [k for k in range(3) if k != axis]
        for side in (0.0, size):
            for i in range(cells):
                for j in range(cells):
                    quad = []
                    for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        p = np.zeros(3)
                        p[axis], p[a], p[b] = side, t[i + du], t[j + dv]
                        quad.append(p)
                    n = np.cross(quad[1] - quad[0], quad[2] - quad[0])
                    if np.dot(n, centre - quad[0]) < 0:
                        quad.reverse()
                    base = len(vertices)
                    vertices.extend(quad)
                    faces.append([base, base + 1, base + 2, base + 3])
    return np.array(vertices), np.array(faces)


@contextlib.contextmanager
def ticking():
    """Counts, in another Python thread, ticks of 1 ms while the block runs: a count well above
    zero shows the block released the GIL. Yields a one-element list holding the count."""
    ticks = [0]
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks[0] += 1
            time.sleep(0.001)

    counter = threading.Thread(target=count)
    counter.start()
    try:
        yield ticks
    finally:
        stop.set()
        counter.join()
