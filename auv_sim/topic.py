"""``python -m auv_sim.topic``: ros2 topic for a pip-only install (:mod:`auv_sim.ros.topic`)."""

from auv_formation.shim import forward

forward(__name__, "auv_sim.ros.topic")
