import os

import pytest

# Nothing a test starts may leave this host.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)


@pytest.fixture(params=["idle", "loaded"])
def load(request):
    """Run the test as it is, and again with a busy process on every core beside it (what a user's laptop
    or a shared CI box looks like): the tests that matter must pass both ways."""
    if request.param == "idle":
        yield None
        return
    from auv_sim.ros.soak import CpuHog

    with CpuHog(os.cpu_count() or 2) as hog:
        yield hog
