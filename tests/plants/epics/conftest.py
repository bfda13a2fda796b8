"""A soft IOC per test on its own free port (served from a thread of the test process), and the client plant
pointed at it: parallel tests never share a port."""

import socket

import pytest

from esdrl.plants.epics.conf import IOCConf
from esdrl.plants.epics.ioc import DEFAULT_CONFIG, SoftIOC, ThreadedIOC


def free_port() -> int:
    """A UDP port free on localhost now (the IOC's search port)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def ioc_conf(**machine) -> IOCConf:
    """The shipped LEBT IOC config (conf/ioc/lebt.yaml) with ``machine`` fields replaced."""
    import yaml

    raw = yaml.safe_load(DEFAULT_CONFIG.read_text())
    raw["machine"].update(machine)
    return IOCConf.from_dict(raw)


@pytest.fixture
def serve():
    """``serve(conf=None, **machine) -> (ThreadedIOC, port)``; every IOC is stopped after the test."""
    started = []

    def start(conf=None, **machine):
        port = free_port()
        ioc = ThreadedIOC(SoftIOC(conf or ioc_conf(**machine)), port).start()
        started.append(ioc)
        return ioc, port

    yield start
    for ioc in started:
        ioc.stop()


@pytest.fixture
def client():
    """``client(port, **kwargs) -> EPICSEnv`` on localhost only; every client is closed after the test."""
    from esdrl.plants.epics.env import EPICSEnv

    made = []

    def make(port, **kwargs):
        kwargs.setdefault("connect_timeout", 5.0)
        kwargs.setdefault("io_timeout", 2.0)
        env = EPICSEnv(address_list=[f"127.0.0.1:{port}"], server_port=port, **kwargs)
        made.append(env)
        return env

    yield make
    for env in made:
        env.close()
