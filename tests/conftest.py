import pytest

from zmpgait.robot.ers7 import ers7
from zmpgait.sim.trial import Simulator


@pytest.fixture(scope="session")
def robot():
    return ers7()


@pytest.fixture(scope="session")
def sim():
    with Simulator(nthread=0) as s:
        yield s
