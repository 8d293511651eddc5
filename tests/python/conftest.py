"""Shared fixtures of the Python module's tests (issue 16), run by ctest as the `python` test:
PYTHONPATH points at build/python, ISOSPLINE_EXE at the command line, ISOSPLINE_SHARED_DATA at
the real CT data (tests that need it skip when it is absent)."""
import os
import pathlib

import numpy as np
import pytest

import isospline

SOURCE_DIR = pathlib.Path(os.environ.get("ISOSPLINE_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))
SHARED_DATA = pathlib.Path(os.environ.get("ISOSPLINE_SHARED_DATA", SOURCE_DIR.parent / "shared" / "data"))
EXE = pathlib.Path(os.environ.get("ISOSPLINE_EXE", SOURCE_DIR / "build" / "isospline"))

HEAD = SHARED_DATA / "vtk-headsq-quarter" / "quarter.nhdr"


@pytest.fixture
def exe():
    if not EXE.exists():
        pytest.skip(f"no isospline executable at {EXE}")
    return EXE


@pytest.fixture
def head_path():
    if not HEAD.exists():
        pytest.skip(f"real CT data absent ({HEAD})")
    return HEAD


@pytest.fixture
def rng():
    return np.random.default_rng(16)


def sphere_array(n=24, radius=0.6):
    """R - |p| sampled on [-1, 1]^3, indexed [z, y, x]: iso 0 is the sphere."""
    axis = np.linspace(-1.0, 1.0, n)
    z, y, x = np.meshgrid(axis, axis, axis, indexing="ij")
    return (radius - np.sqrt(x * x + y * y + z * z)).astype(np.float32)


def sphere_volume(n=24, radius=0.6):
    step = 2.0 / (n - 1)
    return isospline.Volume(sphere_array(n, radius), spacing=(step, step, step), origin=(-1, -1, -1))
