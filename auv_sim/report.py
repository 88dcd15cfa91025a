"""``python -m auv_sim.report``: the report of a recorded bag (:mod:`auv_sim.bags.report`)."""

from auv_formation.shim import forward

forward(__name__, "auv_sim.bags.report")
