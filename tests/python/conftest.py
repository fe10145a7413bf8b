import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def wingfit_bin():
    return os.environ.get("WINGFIT_BIN", str(ROOT / "target" / "release" / "wingfit"))


@pytest.fixture
def wingfit():
    def run(*args, check=True):
        p = subprocess.run([wingfit_bin(), *map(str, args)], capture_output=True, text=True)
        if check and p.returncode != 0:
            raise AssertionError(f"wingfit {' '.join(map(str, args))} failed:\n{p.stderr}")
        return p

    return run


def data_dir(folder):
    """A folder of ../shared/data (or $WINGFIT_DATA): fails under CI=true when missing, else skips."""
    root = pathlib.Path(os.environ.get("WINGFIT_DATA", ROOT.parent / "shared" / "data"))
    d = root / folder
    if d.is_dir():
        return d
    if os.environ.get("CI") == "true":
        pytest.fail(f"real data {d} is missing (set WINGFIT_DATA)")
    pytest.skip(f"NOTICE: real data {d} is missing (set WINGFIT_DATA)")
