import os

import pytest

# Nothing a test starts may leave this host.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)


WALL_CLOCK_FIXTURES = frozenset({"load", "sample_replay", "talker", "bridge"})
"""Fixtures that load the machine (``load``) or whose tests measure wall-clock rates (a real-time replay, a
timer-driven talker): a test using one is marked ``wall_clock``."""


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``-n``): the ``wall_clock`` tests run one after another in one worker (group
    ``wall_clock``), so a test's CPU hogs never land beside another test's rate measurement; the other
    workers run the lockstep and in-process tests, which wait for every message whatever the load. Those
    tests first, then the other slow ones, then the rest, so that the longest start first (collection order
    is the order xdist hands out work; within each class the files' order is kept)."""
    for item in items:
        if WALL_CLOCK_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.wall_clock)
        if item.get_closest_marker("wall_clock"):
            item.add_marker(pytest.mark.xdist_group("wall_clock"))

    def rank(item) -> int:
        return 0 if item.get_closest_marker("wall_clock") else 1 if item.get_closest_marker("slow") else 2

    items.sort(key=rank)


_worker = {"wall_clock_run": False, "niced": False}


@pytest.fixture(autouse=True)
def _lockstep_tests_yield_the_cpu(request):
    """An xdist worker that runs lockstep and in-process tests while another may still be measuring wall-clock
    rates lowers its own priority (nice 5, inherited by the processes its tests start): those tests wait for
    every message whatever the load, a real-time mission beside them must keep its deadlines (measured: a
    one-process real-time bringup beside the default seven-process lockstep bringup left its funnels at
    nice 0). The worker that runs the wall_clock group runs it first (collection order) at normal priority."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        if request.node.get_closest_marker("wall_clock"):
            _worker["wall_clock_run"] = True
        elif not (_worker["wall_clock_run"] or _worker["niced"]):
            os.nice(5)
            _worker["niced"] = True
    yield


@pytest.fixture(params=["idle", "loaded"])
def load(request):
    """Run the test as it is, and again with a busy process on every core beside it (what a user's laptop
    or a shared CI box looks like): the tests that matter must pass both ways. ("idle" adds no load of its
    own; under xdist the other workers' lockstep tests still run beside it.)"""
    if request.param == "idle":
        yield None
        return
    from auv_sim.ros.soak import CpuHog

    with CpuHog(os.cpu_count() or 2) as hog:
        yield hog
