import signal

import pytest

from zmpgait.robot.ers7 import ers7
from zmpgait.sim.trial import Simulator


@pytest.fixture(autouse=True, scope="session")
def _ctrl_c_as_a_terminal_gives_it():
    """SIGINT handled as in a terminal, in the tests and the processes they start.

    A process started in the background of a non-interactive shell (a CI job,
    ``make test &``) inherits SIGINT ignored, and so do its pytest-xdist workers
    and every command a test starts: the tests of Ctrl-C would see nothing. A
    handled signal is not inherited across exec, so this also gives the commands
    the tests start the default handling."""
    old = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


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
