import json
import os

import matplotlib
import numpy as np
import pytest
from hypothesis import settings

matplotlib.use("Agg")

# CI runs the property tests derandomized (HYPOTHESIS_PROFILE=ci in .ci/run), so a landing cannot fail on a
# random find nobody can reproduce; local runs keep hypothesis's random search (the "default" profile).
settings.register_profile("ci", derandomize=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

REFERENCE = os.path.join(os.path.dirname(__file__), "..", "src", "mimopi", "_report", "data", "paper_table3.json")


@pytest.fixture(scope="session")
def table3():
    with open(REFERENCE, encoding="utf-8") as fh:
        return json.load(fh)


@pytest.fixture(scope="session")
def uav():
    from mimopi.examples import uav_guidance

    return uav_guidance()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
