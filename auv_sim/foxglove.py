"""``python -m auv_sim.foxglove``: a live Foxglove view of a running system (:mod:`auv_sim.ros.foxglove`)."""

from auv_formation.shim import forward

forward(__name__, "auv_sim.ros.foxglove")
