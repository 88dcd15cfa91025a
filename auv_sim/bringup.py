"""``python -m auv_sim.bringup``: a whole mission on the node suite (:mod:`auv_sim.ros.bringup`)."""

from auv_formation.shim import forward

forward(__name__, "auv_sim.ros.bringup")
