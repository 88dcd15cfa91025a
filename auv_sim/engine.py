"""The in-process simulation loop: LBV150 fleet + decentralized controllers, no ROS.

A :class:`Simulation` advances a fleet with the control loop of the real
system: at every control step each vehicle's sensors are sampled, its
controller computes a command from those measurements only, and the plant
integrates that command (zero-order hold) with fixed-step RK4 at the physics
rate. Everything is vectorised over vehicles; the log is preallocated.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from auv_formation.control import FormationController
from auv_sim.current import OceanCurrent
from auv_sim.metrics import RunRecord
from auv_sim.model import PlantArrays, dynamics_accel, ground_velocity, relative_velocity, rk4_step
from auv_sim.scenario import Scenario
from auv_sim.sensors import SensorModel


@dataclass
class Log:
    """Samples at every control step k (time ``t[k]``), before the step's command is applied.

    Shapes: K samples, n vehicles, H half-edges (one per measured neighbour).
    """

    t: np.ndarray
    """(K,) mission time [s]."""
    eta: np.ndarray
    """(K, n, 4) true pose [x_n, y_e, z_d, psi] [m, rad, NED]."""
    nu: np.ndarray
    """(K, n, 4) true body velocity over ground [u, v, w, r] [m/s, rad/s, FRD]."""
    tau: np.ndarray
    """(K, n, 4) commanded body forces and torque [N, N m]."""
    p_ref: np.ndarray
    """(K, 3) leader reference position p_d [m, NED]."""
    v_ref: np.ndarray
    """(K, 3) its velocity [m/s, NED]."""
    current: np.ndarray
    """(K, 2) water velocity, north and east [m/s]."""
    v_d: np.ndarray
    """(K, n, dims) commanded body velocity [m/s, FRD]."""
    v_err: np.ndarray
    """(K, n, dims) velocity errors [m/s, FRD]."""
    rho_v: np.ndarray
    """(K, n, dims) velocity funnel widths [m/s]."""
    ctrl_e: np.ndarray
    """(K, H) distance errors as each controller measured them [m]."""
    wall_time: float = 0.0
    """Wall-clock time of the loop [s]."""

    def record(self, sc: Scenario) -> RunRecord:
        """The ground-truth :class:`RunRecord` for the metrics and figures."""
        psi = self.eta[..., 3]
        c, s = np.cos(psi), np.sin(psi)
        u, v, w = self.nu[..., 0], self.nu[..., 1], self.nu[..., 2]
        vel = np.stack([c * u - s * v, s * u + c * v, w], axis=-1)
        g = sc.formation.graph
        lo, hi = sc.controller.funnel.for_distances(sc.formation.d_star()).bounds_over(self.t)
        return RunRecord(t=self.t, position=self.eta[..., :3].copy(), velocity=vel, heading=psi.copy(),
                         tau=self.tau, edges=g.edges, d_star=sc.formation.d_star(), rho_lo=lo, rho_hi=hi,
                         p_ref=self.p_ref, v_ref=self.v_ref, leader=sc.leader, dims=sc.controller.dims,
                         v_err=self.v_err, rho_v=self.rho_v, current=self.current)


class Simulation:
    """A fleet under decentralized control; ``run()`` flies the scenario and returns the :class:`Log`."""

    def __init__(self, scenario: Scenario, x0: np.ndarray | None = None, current: OceanCurrent | None = None) -> None:
        sc = self.sc = scenario
        self.current = current if current is not None else OceanCurrent(sc.current, np.random.default_rng(sc.seed + 1))
        start = sc.initial_state() if x0 is None else np.array(x0, dtype=float)
        # Start at rest over ground: velocity relative to the water is minus the current.
        water0 = self.current.velocity(0.0)[:2, None] * np.ones(sc.n)
        self.x = start.copy()
        self.x[4:] = relative_velocity(start[3], start[4:], water0)
        g = sc.formation.graph
        self.owner, self.other, self.row = g.half_edges()
        leader = np.zeros(sc.n, dtype=bool)
        leader[sc.leader] = True
        self._ref = None
        self.controller = FormationController(sc.controller, self.owner, sc.formation.d_star()[self.row], leader,
                                              reference=self._reference)
        self.plant = PlantArrays(sc.plant, (sc.n,))
        self.sensors = SensorModel(self.owner, self.other, sc.n, sc.controller.funnel.sensing_range)

    def _reference(self, t: float):
        k = self._k
        return self._ref[0][k], self._ref[1][k]

    def run(self, duration: float | None = None) -> Log:
        sc = self.sc
        T = sc.duration if duration is None else duration
        dt_c = sc.control_period
        sub = sc.substeps
        h = dt_c / sub
        K = int(round(T / dt_c)) + 1
        n, H, dims = sc.n, len(self.owner), sc.controller.dims
        t_grid = np.arange(K) * dt_c
        p_ref, v_ref, _ = sc.trajectory.sample(t_grid)
        self._ref = (p_ref, v_ref)
        # Water at every RK4 stage time (t, t + h/2, t + h of each physics step), shaped per vehicle.
        t_stage = np.arange(2 * (K - 1) * sub + 1) * (0.5 * h)
        water = np.ascontiguousarray(np.repeat(self.current.velocity(t_stage)[:, :2, None], n, axis=2))
        # Preallocated; the loop stores only what it cannot recompute, the rest is filled after it.
        xs = np.empty((K, 8, n))
        log = Log(t=t_grid, eta=np.empty((K, n, 4)), nu=np.empty((K, n, 4)), tau=np.empty((K, n, 4)),
                  p_ref=p_ref, v_ref=v_ref, current=water[::2 * sub, :, 0].copy(), v_d=np.empty((K, n, dims)),
                  v_err=np.empty((K, n, dims)), rho_v=np.empty((K, n, dims)), ctrl_e=np.empty((K, H)))
        ctrl = self.controller
        measure = self.sensors.measure
        plant = self.plant
        x = self.x
        start = time.perf_counter()
        for k in range(K):
            self._k = k
            t = float(t_grid[k])
            i0 = 2 * k * sub
            m, _ = measure(x, water[i0])
            tau, st = ctrl.step(t, m)
            xs[k] = x
            log.tau[k] = tau
            log.v_d[k] = st.v_d
            log.ctrl_e[k] = st.e
            if k == K - 1:
                break
            u = plant.input_acceleration(tau.T)
            for j in range(sub):
                i = i0 + 2 * j
                x = rk4_step(dynamics_accel, t + j * h, x, h, u, plant, (water[i], water[i + 1], water[i + 2]))
        log.wall_time = time.perf_counter() - start
        self.x = x
        # Ground truth and the controllers' velocity view, from the stored states (vectorised over time).
        log.eta[:] = xs[:, :4].transpose(0, 2, 1)
        log.nu[:] = ground_velocity(xs.transpose(1, 0, 2), water[::2 * sub].transpose(1, 0, 2)).transpose(1, 2, 0)
        log.v_err[:] = log.nu[..., :dims] - log.v_d
        log.rho_v[:] = ctrl.velocity_funnel(t_grid)
        return log
