"""``python -m auv_sim.record``: record a running system into a bag (:mod:`auv_sim.ros.record`)."""

from auv_formation.shim import forward

forward(__name__, "auv_sim.ros.record")
