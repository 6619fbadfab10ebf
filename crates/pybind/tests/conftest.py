import os
import sys

import pytest

import smarod

# bench/scipy_reference.py is the independent SciPy implementation the tests compare with.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "bench"))


@pytest.fixture(scope="session")
def robot():
    return smarod.Robot.paper()
