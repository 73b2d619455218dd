import os
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

DATA_DIR = Path(os.environ.get("GECKOOPT_DATA", Path(__file__).resolve().parents[1] / ".." / "shared" / "data")).resolve()


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """The lab's recordings (env GECKOOPT_DATA, default ../shared/data); skip if absent."""
    if not (DATA_DIR / "2020_01_GaitLawExp").is_dir():
        pytest.skip(f"real recordings not found at {DATA_DIR} (set GECKOOPT_DATA)")
    return DATA_DIR
