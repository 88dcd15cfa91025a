"""``python -m auv_sim.bag``: bag tools without ROS (:mod:`auv_sim.bags.info`)."""

from auv_formation.shim import forward

forward(__name__, "auv_sim.bags.info")
