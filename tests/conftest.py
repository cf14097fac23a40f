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


def interrupt_after(cfg, out, generation: int) -> None:
    """Run the evolution of ``cfg`` in ``out`` and stop it (as Ctrl-C would) once
    ``generation`` generations are checkpointed."""
    from zmpgait.evolution.run import Evolution

    def stop(p):
        if p.generation >= generation:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        Evolution(cfg, out).run(progress=stop)
