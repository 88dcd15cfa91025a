"""The numpy core must never import rclpy (it runs in batch studies, tests and on machines without ROS)."""

import subprocess
import sys

CORE = ["auv_formation.graph", "auv_formation.performance", "auv_formation.control", "auv_formation.trajectory",
        "auv_formation.formation", "auv_formation.config", "auv_sim.model", "auv_sim.current", "auv_sim.sensors",
        "auv_sim.scenario", "auv_sim.engine", "auv_sim.metrics", "auv_sim.study", "auv_sim.figures"]


def test_core_modules_do_not_import_rclpy():
    code = ("import sys\n" + "".join(f"import {m}\n" for m in CORE)
            + "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py', 'rmw')]\n"
            + "print(','.join(bad))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == ""
