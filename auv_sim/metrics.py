"""Mission metrics, computed the same way for the in-process study, the ROS bringup and a bag report.

Everything is measured against ground truth: true positions of every
vehicle, the funnel bounds each edge had at each sample, the leader's
reference and the commanded wrenches. The inputs are plain arrays so the
three producers (study log, live ROS run, bag) share one implementation.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np


@dataclass
class RunRecord:
    """Time series of one run, sampled at the control steps.

    Shapes: K samples, n vehicles, m edges; positions in NED [m].
    """

    t: np.ndarray
    """(K,) mission time [s]."""
    position: np.ndarray
    """(K, n, 3) true positions [m, NED]."""
    velocity: np.ndarray
    """(K, n, 3) true velocities over ground [m/s, NED world frame]."""
    heading: np.ndarray
    """(K, n) true heading [rad]."""
    tau: np.ndarray
    """(K, n, 4) commanded body wrench [N, N, N, N m]."""
    edges: tuple[tuple[int, int], ...]
    d_star: np.ndarray
    """(m,) desired distances [m]."""
    rho_lo: np.ndarray
    """(K, m) lower funnel widths [m]."""
    rho_hi: np.ndarray
    """(K, m) upper funnel widths [m]."""
    p_ref: np.ndarray
    """(K, 3) leader reference position [m, NED]."""
    v_ref: np.ndarray
    """(K, 3) leader reference velocity [m/s, NED]."""
    leader: int
    dims: int
    v_err: np.ndarray | None = None
    """(K, n, dims) velocity errors against ground truth [m/s, body axes]: the true velocity over ground
    minus the controller's command v_d, if known (from a recording without v_d: the controller's own view)."""
    rho_v: np.ndarray | None = None
    """(K, n, dims) velocity funnel widths [m/s], if known."""
    current: np.ndarray | None = None
    """(K, 2) water velocity north, east [m/s], if known."""
    s_ref: np.ndarray | None = None
    """(K,) the leader's reference time [s] (its paced trajectory clock), if known."""

    @property
    def n(self) -> int:
        return self.position.shape[1]

    def edge_distances(self) -> np.ndarray:
        """(K, m) true edge lengths [m] in the formation's dimensions."""
        E = np.asarray(self.edges, dtype=np.intp).reshape(-1, 2)
        p = self.position[..., : self.dims]
        return np.linalg.norm(p[:, E[:, 0]] - p[:, E[:, 1]], axis=-1)

    def edge_errors(self) -> np.ndarray:
        """(K, m) true distance errors e_ij = ||p_i - p_j|| - d*_ij [m]."""
        return self.edge_distances() - self.d_star


def breaches(rec: RunRecord) -> list[dict]:
    """Every interval during which an edge's true error left its funnel: edge, start, end, worst error."""
    e = rec.edge_errors()
    outside = ~((e > -rec.rho_lo) & (e < rec.rho_hi))
    out = []
    for k, (i, j) in enumerate(rec.edges):
        col = outside[:, k]
        if not col.any():
            continue
        for a, b in _intervals(col):
            seg = e[a:b, k]
            worst = seg[np.argmax(np.abs(seg))]
            out.append(
                {
                    "edge": [int(i), int(j)],
                    "start_s": float(rec.t[a]),
                    "end_s": float(rec.t[b - 1]),
                    "worst_error_m": float(worst),
                }
            )
    out.sort(key=lambda d: d["start_s"])
    return out


def link_outages(distance: list[dict], velocity: list[dict], events: list[dict]) -> list[dict]:
    """Per ``link_up`` event of a ``--hosts netns`` mission (``events``): the vehicle, the interval its link was
    down [s of sim time], the distance-funnel breaches (``distance``, :func:`breaches`) from its start on the
    vehicle's edges and on the others (the rest of the fleet), the velocity-funnel breaches (``velocity``,
    :func:`velocity_breaches`) from then on (any vehicle), and how long after the link came back every
    funnel, distance and velocity, held again (0: none was left)."""
    out = []
    for ev in events:
        if ev.get("event") != "link_up":
            continue
        v, (a, b) = ev["vehicle"], ev["down_s"]
        after = [x for x in distance if x["end_s"] >= a]
        v_after = [x for x in velocity if x["end_s"] >= a]
        out.append(
            {
                "vehicle": v,
                "down_s": [a, b],
                "breaches_on_its_edges": sum(v in x["edge"] for x in after),
                "breaches_elsewhere": sum(v not in x["edge"] for x in after),
                "velocity_breaches": len(v_after),
                "funnels_held_again_after_s": max([0.0, *(x["end_s"] - b for x in after + v_after)]),
            }
        )
    return out


def _intervals(col: np.ndarray) -> list[tuple[int, int]]:
    """(first, last + 1) sample of every run of True in ``col`` (K,)."""
    flips = np.flatnonzero(np.diff(np.concatenate([[0], col.astype(np.int8), [0]])))
    return list(zip(flips[0::2].tolist(), flips[1::2].tolist(), strict=True))


def velocity_breaches(t: np.ndarray, ratio: np.ndarray) -> list[dict]:
    """Every interval during which a vehicle's velocity error left its funnel on some axis, from the times
    (K,) [s] and ``ratio`` = |v_err| / rho_v (K, n, dims): vehicle, axis, start, end, worst ratio."""
    out = []
    for i in range(ratio.shape[1]):
        for a in range(ratio.shape[2]):
            col = ratio[:, i, a]
            for lo, hi in _intervals(col >= 1.0):
                out.append(
                    {
                        "vehicle": i,
                        "axis": "uvw"[a],
                        "start_s": float(t[lo]),
                        "end_s": float(t[hi - 1]),
                        "worst_ratio": float(col[lo:hi].max()),
                    }
                )
    out.sort(key=lambda d: d["start_s"])
    return out


@dataclass(frozen=True)
class Spec:
    """What a run must meet: Theorem 1 of the paper as checks, plus what a real vehicle needs.

    The funnel numbers are the controller's (``controller.funnel``), the force limit the thrusters'; the
    leader's tracking and the share of saturated samples are the scenario's ``spec:`` section.
    """

    safety_distance: float = 0.4
    """Every pair of vehicles stays farther apart [m] (collision avoidance)."""
    sensing_range: float = 4.0
    """Every edge stays shorter [m] (connectivity: relative localization)."""
    steady_state_error: float = 0.1
    """After ``settle_time``, every edge error stays below this [m] (rho_inf)."""
    settle_time: float = 25.0
    """When the steady-state checks start [s] (the funnels' exp(-t/5) has decayed by then)."""
    leader_tracking_rms: float = 0.25
    """After ``settle_time``, the leader's rms distance from its reference stays below this [m]."""
    leader_tracking_max: float = 0.5
    """... and its largest distance [m]."""
    max_force: float = 30.0
    """No commanded force beyond this per axis [N] (what the thrusters give)."""
    max_saturated_share: float = 0.05
    """At most this share of the vehicle-samples has a force axis at ``max_force`` (no chattering)."""
    max_schedule_delay: float = 60.0
    """At the end of the run the leader's paced reference is at most this far behind its plan [s] (the
    forming phase, turns taken slower and waiting for the formation all count): a fleet that cannot fly the
    mission fails here even when its leader waits for it (:mod:`auv_formation.pace`)."""
    shape: tuple[tuple[float, ...], ...] | None = None
    """The desired formation q (n rows, dims columns) [m]: after ``settle_time`` every *pair* of vehicles,
    measuring each other or not, is within ``shape_tolerance`` of its desired distance, so the fleet is in
    this shape up to a rigid motion (or the mirror image of the whole). The edges' funnels cannot see a
    flip, a realization in which some vehicles sit on the mirror side of their neighbours; this check can.
    None: not evaluated."""
    shape_tolerance: float = 0.0
    """[m]; 0 means half the closest desired pair distance (a flipped vehicle lands near another's slot)."""

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> Spec:
        known = {f.name for f in dataclasses.fields(cls)}
        out = {k: float(v) for k, v in data.items() if k in known and k != "shape"}
        if data.get("shape") is not None:
            out["shape"] = tuple(tuple(float(c) for c in row) for row in data["shape"])
        return cls(**out)

    def desired_pairs(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(pairs (P, 2), desired distances (P,)) of every pair of the desired shape, or None."""
        if self.shape is None:
            return None
        q = np.asarray(self.shape, dtype=float)
        P = pair_index(len(q))
        return P, np.linalg.norm(q[P[:, 0]] - q[P[:, 1]], axis=-1)

    def shape_bound(self) -> float:
        """The tolerance of the shape check [m] (see :attr:`shape_tolerance`)."""
        if self.shape_tolerance > 0 or self.shape is None:
            return self.shape_tolerance
        return 0.5 * float(self.desired_pairs()[1].min())


def pair_index(n: int) -> np.ndarray:
    """Every pair (i < j) of n vehicles, shape (n (n - 1) / 2, 2)."""
    i, j = np.triu_indices(n, 1)
    return np.stack([i, j], axis=1).astype(np.intp)


def pair_extremes(
    p: np.ndarray, desired: tuple[np.ndarray, np.ndarray] | None, settled: np.ndarray, block: int = 256
) -> tuple[float, list[int] | None, float]:
    """Over every pair of vehicles and sample of positions ``p`` (K, n, d): the closest approach [m], the
    pair that had it, and the largest |distance - desired| after settling [m] (nan if ``desired`` is None
    or nothing settled); in blocks of samples, so 100 vehicles (4950 pairs) stay small in memory."""
    K, n, _ = p.shape
    P = pair_index(n) if desired is None else desired[0]
    closest, which, worst = math.inf, None, math.nan
    for a in range(0, K, block):
        d = np.linalg.norm(p[a : a + block, P[:, 0]] - p[a : a + block, P[:, 1]], axis=-1)  # (b, P)
        k = int(np.argmin(d.min(axis=0)))
        if d[:, k].min() < closest:
            closest, which = float(d[:, k].min()), [int(P[k, 0]), int(P[k, 1])]
        s = settled[a : a + block]
        if desired is not None and s.any():
            err = float(np.abs(d[s] - desired[1]).max())
            worst = err if math.isnan(worst) else max(worst, err)
    return closest, which, worst


def compute_metrics(rec: RunRecord, spec: Spec, wall_time: float | None = None, events: list[dict] = ()) -> dict:
    """The metrics of ``metrics.json`` (see docs/metrics) and the specification's checks; plain Python floats.
    ``events``: a bringup's (``link_up`` ones add ``link_outages``, :func:`link_outages`)."""
    e = rec.edge_errors()
    dist = e + rec.d_star
    inside = (e > -rec.rho_lo) & (e < rec.rho_hi)
    settled = rec.t >= spec.settle_time
    p = rec.position[..., : rec.dims]
    desired = spec.desired_pairs() if spec.shape is not None and len(spec.shape) == rec.n else None
    pair_min, closest, shape_err = pair_extremes(p, desired, settled)
    lead_err = np.linalg.norm(p[:, rec.leader] - rec.p_ref[:, : rec.dims], axis=-1)
    sim_time = float(rec.t[-1] - rec.t[0]) if len(rec.t) > 1 else 0.0
    forces = rec.tau[..., :3]
    m: dict = {
        "funnel_violations": int((~inside).any(axis=1).sum()),
        "max_abs_edge_error_after_settle_m": float(np.abs(e[settled]).max()) if settled.any() else math.nan,
        "min_edge_distance_m": float(dist.min()),
        "max_edge_distance_m": float(dist.max()),
        "min_pair_distance_m": pair_min,
        "closest_pair": closest,
        "shape_error_after_settle_m": shape_err,
        "leader_tracking_rms_m": float(np.sqrt(np.mean(lead_err[settled] ** 2))) if settled.any() else math.nan,
        "leader_tracking_max_after_settle_m": float(lead_err[settled].max()) if settled.any() else math.nan,
        "max_thrust_n": float(np.abs(forces).max()),
        "max_torque_nm": float(np.abs(rec.tau[..., 3]).max()),
        "saturated_share": saturated_share(forces, spec.max_force),
        "forces_finite": bool(np.isfinite(rec.tau).all()),
        "samples": int(len(rec.t)),
        "settle_time_s": float(spec.settle_time),
        "sim_time_s": sim_time,
    }
    if rec.s_ref is not None and len(rec.t) and np.isfinite(rec.s_ref[-1]):
        m["schedule_delay_s"] = float(rec.t[-1] - rec.s_ref[-1])
    vb: list[dict] = []
    if rec.v_err is not None and rec.rho_v is not None:
        ratio = np.abs(rec.v_err) / rec.rho_v  # (K, n, dims)
        m["velocity_funnel_violations"] = int((ratio >= 1.0).any(axis=(1, 2)).sum())
        m["max_velocity_error_ratio"] = float(ratio.max())
        vb = velocity_breaches(rec.t, ratio)
        m["velocity_breaches"] = vb[:50]
        m["velocity_breach_count"] = len(vb)
    br = breaches(rec)
    if any(ev.get("event") == "link_up" for ev in events):
        m["link_outages"] = link_outages(br, vb, events)
    m["first_violation_s"] = br[0]["start_s"] if br else None
    m["breaches"] = br[:50]
    m["breach_count"] = len(br)
    m["breaches_per_edge"] = breaches_per_edge(br)
    if wall_time is not None:
        m["wall_time_s"] = float(wall_time)
        m["realtime_factor"] = sim_time / wall_time if wall_time > 0 else math.inf
    m["spec"] = check_spec(m, spec)
    return m


def saturated_share(forces: np.ndarray, limit: float) -> float:
    """Share of the vehicle-samples (..., n, 3) with a force axis at ``limit`` [N]."""
    if not forces.size:
        return math.nan
    return float(np.count_nonzero((np.abs(forces) >= limit * (1.0 - 1e-9)).any(axis=-1)) / (forces.size // 3))


@dataclass(frozen=True)
class Check:
    """One claim of the specification: metric ``key`` compared with a bound (``op``: "<", "<=", ">", "==")."""

    name: str
    key: str
    op: str
    bound: float | bool
    column: str = ""
    """Its short name in a table (the suite's columns)."""

    def holds(self, value) -> bool | None:
        """True, False, or None when the value is missing or not a number (not evaluated)."""
        if value is None or (isinstance(value, float) and not math.isfinite(value)):
            return None
        return {"<": value < self.bound, "<=": value <= self.bound, ">": value > self.bound, "==": value == self.bound}[
            self.op
        ]

    def miss(self, value) -> str:
        """How a failed check missed: the value, the bound and by how much."""
        if isinstance(self.bound, bool) or self.op == "==":
            return f"{self.key} = {value!r} (needs {self.bound!r})"
        return f"{self.key} = {value:.4g}, needs {self.op} {self.bound:.4g} (missed by {abs(value - self.bound):.3g})"


def checks_of(spec: Spec) -> tuple[Check, ...]:
    """The specification as checks: Theorem 1 of the paper (funnels, collision-free, connected, steady
    state, leader tracking), what a real vehicle needs (bounded, unsaturated, finite inputs) and no flip."""
    ss, shape = f"after {spec.settle_time:g} s", spec.shape_bound()
    rows = (  # (what, metric, relation, bound, the suite's column)
        ("distance funnels: every edge inside its funnel at every sample", "funnel_violations", "==", 0, "dist"),
        ("velocity funnels: every vehicle and axis inside its funnel", "velocity_funnel_violations", "==", 0, "vel"),
        (f"collision-free: every pair farther than {spec.safety_distance:g} m", "min_pair_distance_m", ">",
         spec.safety_distance, "coll"),
        (f"connected: every edge shorter than {spec.sensing_range:g} m", "max_edge_distance_m", "<",
         spec.sensing_range, "conn"),
        (f"steady state: max |e| {ss} below {spec.steady_state_error:g} m", "max_abs_edge_error_after_settle_m", "<",
         spec.steady_state_error, "ss"),
        (f"leader tracking {ss}: rms below {spec.leader_tracking_rms:g} m", "leader_tracking_rms_m", "<",
         spec.leader_tracking_rms, "lead"),
        (f"leader tracking {ss}: max below {spec.leader_tracking_max:g} m", "leader_tracking_max_after_settle_m", "<",
         spec.leader_tracking_max, "lmax"),
        (f"bounded inputs: peak force at most {spec.max_force:g} N", "max_thrust_n", "<=",
         spec.max_force * (1.0 + 1e-9), "peak"),
        (f"bounded inputs: at most {100 * spec.max_saturated_share:g} % of samples saturated", "saturated_share", "<=",
         spec.max_saturated_share + 1e-12, "sat"),
        ("forces finite", "forces_finite", "==", True, "fin"),
        (f"schedule: the reference at most {spec.max_schedule_delay:g} s behind its plan at the end",
         "schedule_delay_s", "<=", spec.max_schedule_delay, "sched"),
        (f"no flips: {ss} every pair within {shape:.3g} m of the desired shape", "shape_error_after_settle_m", "<",
         shape, "shape"),
    )  # fmt: skip
    return tuple(Check(*row) for row in rows)


def check_spec(m: dict, spec: Spec) -> dict:
    """Each claim of the specification (:func:`checks_of`): True (holds), False (fails) or None (not
    evaluated: a run shorter than the settle time, a quantity that was not recorded, a value that is not a
    number, no desired shape to compare with). The run passes only when every check is True: NaN never
    reads as a pass. ``missed`` says by how much each failed check missed."""
    checks, missed = {}, {}
    for c in checks_of(spec):
        value = m.get(c.key)
        ok = c.holds(value)
        checks[c.name] = ok
        if ok is False:
            missed[c.name] = c.miss(value)
    not_evaluated = [name for name, ok in checks.items() if ok is None]
    return {
        "passed": all(ok is True for ok in checks.values()),
        "checks": checks,
        "not_evaluated": not_evaluated,
        "missed": missed,
    }


def missed_checks(verdicts: list[dict]) -> dict[str, list[tuple[int, str]]]:
    """Per check that some run fails or could not evaluate (:func:`check_spec`'s verdicts, one per run):
    the runs' indices, each with how it missed ("not evaluated" when it could not be)."""
    out: dict[str, list[tuple[int, str]]] = {}
    for r, v in enumerate(verdicts):
        for name, ok in v["checks"].items():
            if ok is not True:
                out.setdefault(name, []).append((r, v["missed"].get(name, "not evaluated")))
    return out


def summary(m: dict) -> str:
    """A few lines for the terminal."""
    spec = m["spec"]
    lines = [
        f"funnel violations            {m['funnel_violations']}",
        f"max |e| after {m['settle_time_s']:g} s          {m['max_abs_edge_error_after_settle_m']:.4f} m"
        + ("  (run shorter than the settle time)" if math.isnan(m["max_abs_edge_error_after_settle_m"]) else ""),
        f"edge distance range          {m['min_edge_distance_m']:.3f} .. {m['max_edge_distance_m']:.3f} m",
        f"min pair distance            {m['min_pair_distance_m']:.3f} m (vehicles {m['closest_pair']})",
        f"shape error after {m['settle_time_s']:g} s      "
        f"{m.get('shape_error_after_settle_m', math.nan):.3f} m (every pair)",
        f"leader tracking rms / max    "
        f"{m['leader_tracking_rms_m']:.3f} / {m['leader_tracking_max_after_settle_m']:.3f} m",
        f"max thrust / torque          {m['max_thrust_n']:.1f} N / {m['max_torque_nm']:.2f} N m, "
        f"{100 * m['saturated_share']:.1f} % of samples saturated",
    ]
    if "velocity_funnel_violations" in m:
        lines.append(
            f"velocity funnel violations   {m['velocity_funnel_violations']}"
            + (f"  ({velocity_breach_text(m)})" if m.get("velocity_breaches") else "")
        )
    if "schedule_delay_s" in m:
        lines.append(f"schedule delay at the end    {m['schedule_delay_s']:.1f} s")
    if "realtime_factor" in m:
        lines.append(
            f"sim / wall time              {m['sim_time_s']:.1f} s / {m['wall_time_s']:.2f} s "
            f"= {m['realtime_factor']:.{0 if m['realtime_factor'] >= 10 else 2}f}x real time"
        )
    if "command_latency_p50_ms" in m:
        lines.append(
            f"command latency p50 / p99    {m['command_latency_p50_ms']:.1f} / {m['command_latency_p99_ms']:.1f} ms "
            "(a step's samples to its commands acting)"
        )
    for o in m.get("link_outages", []):
        lines.append(
            f"link outage                  vehicle {o['vehicle']} cut off "
            f"{o['down_s'][0]:.1f} .. {o['down_s'][1]:.1f} s; "
            f"distance-funnel breaches {o['breaches_on_its_edges']} on its edges, {o['breaches_elsewhere']} "
            f"elsewhere, {o['velocity_breaches']} velocity-funnel; every funnel held again "
            f"{o['funnels_held_again_after_s']:.1f} s after its return"
        )
    lines += breach_lines(m)
    for name, ok in spec["checks"].items():
        lines.append(
            f"  [{'pass' if ok else ('n/a ' if ok is None else 'FAIL')}] {name}"
            + ("  (not evaluated)" if ok is None else "")
        )
    lines.append(
        "specification: "
        + (
            "PASSED"
            if spec["passed"]
            else "NOT EVALUATED"
            if spec["not_evaluated"] and not any(ok is False for ok in spec["checks"].values())
            else "FAILED"
        )
    )
    return "\n".join(lines)


def velocity_breach_text(m: dict, limit: int = 3) -> str:
    """The first velocity-funnel breaches in words, e.g. ``vehicle 2 v 13.20-13.28 s (1.60 rho_v)``."""
    vb = m.get("velocity_breaches") or []
    words = [
        f"vehicle {b['vehicle']} {b['axis']} {b['start_s']:.2f}-{b['end_s']:.2f} s ({b['worst_ratio']:.2f} rho_v)"
        for b in vb[:limit]
    ]
    more = m.get("velocity_breach_count", len(vb)) - len(words)
    return "; ".join(words) + (f"; {more} more" if more > 0 else "")


def breaches_per_edge(breaches: list[dict]) -> list[dict]:
    """Every breach interval grouped per edge: count, first start, last end, worst error; worst first."""
    per: dict[tuple[int, int], dict] = {}
    for b in breaches:
        key = (int(b["edge"][0]), int(b["edge"][1]))
        g = per.setdefault(
            key, {"edge": list(key), "count": 0, "first_s": b["start_s"], "last_s": b["end_s"], "worst_error_m": 0.0}
        )
        g["count"] += 1
        g["first_s"] = min(g["first_s"], b["start_s"])
        g["last_s"] = max(g["last_s"], b["end_s"])
        if abs(b["worst_error_m"]) > abs(g["worst_error_m"]):
            g["worst_error_m"] = b["worst_error_m"]
    return sorted(per.values(), key=lambda g: -abs(g["worst_error_m"]))


def breach_lines(m: dict, limit: int = 10) -> list[str]:
    """Terminal lines for the breaches, per edge, edges touching a faulted vehicle marked."""
    per = m.get("breaches_per_edge") or []
    if not per:
        return []
    faulted = {f["vehicle"]: f for f in m.get("faults", [])}
    lines = [f"funnel breaches              {m.get('breach_count', 0)} intervals on {len(per)} edges"]
    for g in per[:limit]:
        i, j = g["edge"]
        note = ""
        for v in (i, j):
            if v in faulted:
                f = faulted[v]
                until = f" for {f['for_s']:g} s" if "for_s" in f else ""
                note = f"  <- edge to vehicle {v} ({f['kind']} at {f['at_s']:g} s{until})"
        lines.append(
            f"  edge ({i}, {j}): {g['count']:4d} x, {g['first_s']:7.2f} .. {g['last_s']:7.2f} s, "
            f"worst e = {g['worst_error_m']:+.3f} m{note}"
        )
    if len(per) > limit:
        lines.append(f"  ... {len(per) - limit} more edges in metrics.json")
    return lines
