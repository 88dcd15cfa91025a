# The mission suite (python -m auv_sim.suite): the missions users fly, each a row of overrides on the
# base scenario, flown in process for every seed. One controller and one gain rule for all of them: no
# row sets a gain.
base: seabed_scan.yaml
seeds: [1, 2, 3, 4, 5]
quick: [paper-now, survey, lattice10, cube12]   # --quick: what the tests fly (seed 1)
targets: [lattice50, lattice100, cube27]        # rows whose misses the suite reports by how much

rows:
  paper:                       # the paper's study as published: a 20 s hold, then the compass box
    {}
  paper-now: &paper-now        # the same, the leader moving from t = 0
    trajectory: {start_time_s: 0}
  survey: &survey              # a lawnmower survey in a stronger current
    duration_s: 240
    trajectory: {kind: lawnmower, track_length_m: 20, spacing_m: 6, tracks: 3, speed_mps: 0.4, start_time_s: 0}
    current: {min_speed_mps: 0.2, max_speed_mps: 0.4}
  paper-now-bluerov2:          # paper-now and survey flown by BlueROV2 Heavies (auv_formation/vehicles/bluerov2.yaml)
    <<: *paper-now
    vehicle: bluerov2
  survey-bluerov2:
    <<: *survey
    vehicle: bluerov2
  circle:
    trajectory: {kind: circle, radius_m: 4.0, speed_mps: 0.5, start_time_s: 0}
  slow:
    duration_s: 160
    trajectory: {speed_mps: 0.25, legs: 6, start_time_s: 0}
  fast:
    duration_s: 100
    trajectory: {speed_mps: 0.75, start_time_s: 0}
  ring8:
    fleet: {vehicles: 8, formation: {kind: ring, spacing_m: 1.5}, edges: null}
    trajectory: {start_time_s: 0}
  lattice10:
    fleet: {vehicles: 10, formation: {kind: lattice, spacing_m: 1.5}, edges: null}
    trajectory: {start_time_s: 0}
  lattice25:
    fleet: {vehicles: 25, formation: {kind: lattice, spacing_m: 1.5}, edges: null}
    trajectory: {start_time_s: 0}
  lattice50:
    fleet: {vehicles: 50, formation: {kind: lattice, spacing_m: 1.5}, edges: null}
    trajectory: {start_time_s: 0}
  lattice100:
    fleet: {vehicles: 100, formation: {kind: lattice, spacing_m: 1.5}, edges: null}
    trajectory: {start_time_s: 0}
  cube12:
    duration_s: 160
    fleet: {vehicles: 12, formation: {kind: lattice, spacing_m: 1.5}, edges: null}
    controller: {dims: 3}
    trajectory: {kind: lawnmower, track_length_m: 20, spacing_m: 6, tracks: 2, speed_mps: 0.4, start_time_s: 0}
  cube27:
    duration_s: 160
    fleet: {vehicles: 27, formation: {kind: lattice, spacing_m: 1.5}, edges: null}
    controller: {dims: 3}
    trajectory: {kind: lawnmower, track_length_m: 20, spacing_m: 6, tracks: 2, speed_mps: 0.4, start_time_s: 0}
