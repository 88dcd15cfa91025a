"""``python -m auv_sim.rosparams``: ROS parameter files from a scenario (:mod:`auv_sim.ros.params`)."""

from auv_formation.shim import forward

forward(__name__, "auv_sim.ros.params")
