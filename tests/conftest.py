"""Shared fixtures. The real CMU trials are read from KICKLIB_DATA_DIR (the Makefile and
.ci/run point it at ../shared/data/cmu_subject10); tests never download."""

import os
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")


@pytest.fixture(scope="session")
def cmu_dir() -> Path:
    folder = os.environ.get("KICKLIB_DATA_DIR")
    if not folder or not (Path(folder) / "10.asf").is_file():
        pytest.fail("KICKLIB_DATA_DIR must name a folder with the CMU subject 10 files "
                    "(make test sets it to ../shared/data/cmu_subject10)")
    return Path(folder)
