# Leaderboard suite, version 3: suite v2 (the paper's grid on the quarter car, Tables V-VII, and on the
# full car, Tables II-IV) plus the references of issue 13: `mpc` (constrained MPC on lqg's Kalman
# estimate, OSQP every step), `clairvoyant` (the non-causal ceiling: the realised road known in
# advance) and `hinf-comfort` (the H-infinity design that keeps comfort), listed under `references`
# (baselines.policies.SUITE_OPT_IN: suites v1 and v2 do not run them).
#
# Versioned and fixed, as suite_v1.yml: aero_bench/leaderboard/suite.py records the sha256 of its
# content (canonical JSON of the parsed YAML, `description` and comments excluded) in SUITE_HASHES and
# refuses a file declaring `version: 3` with other content.  Any change is a new version.
#
# Each vehicle is ranked on its own; `lqr` and `clairvoyant` are marked not realisable (shown, not
# ranked); every policy has a "headroom captured" column (its road-holding improvement over the
# clairvoyant's on the same roads) where the clairvoyant runs (the quarter car: it reads the full state).
version: 3
name: paper-grid-references
description: >-
  The seven distinct conditions of the paper's experiments on the quarter car (as suite v1) and on
  the full car: speed 150/200/250 km/h at IRI 3.5 m/km and S = 0.1 m^2; IRI 2/3.5/5 m/km at
  200 km/h; airfoil area 0.05/0.1/0.15 m^2 at 200 km/h.  Held-out road seeds (agents/seeds.py),
  20 roads x 60 s per condition, 200 Hz.  Adds the mpc and clairvoyant references (issue 13).  The full car's road (two coherent tracks, the rear wheels
  on the front tracks L / V later) is drawn from the same seeds; its numbers are the front-left
  corner's, as the paper's Tables II-IV.

# Environment keywords shared by every condition of both vehicles (aero_env.config.make_config).
env:
  control_hz: 200.0
  physics_hz: 1000.0
  duration_s: 60.0
  metric_convention: H2

seeds:
  first: 1000000
  count: 20

quick:
  seed_count: 5
  duration_s: 20.0

# Per vehicle (a vehicle section may override it).
reference_policy: hinf-wheelhop

vehicles:
  - id: quarter_car
    env_id: AeroQuarterCar-v0
    conditions:
      - {id: v150,    speed_kmh: 150.0, iri: 3.5, airfoil_area: 0.10}
      - {id: nominal, speed_kmh: 200.0, iri: 3.5, airfoil_area: 0.10}
      - {id: v250,    speed_kmh: 250.0, iri: 3.5, airfoil_area: 0.10}
      - {id: iri2,    speed_kmh: 200.0, iri: 2.0, airfoil_area: 0.10}
      - {id: iri5,    speed_kmh: 200.0, iri: 5.0, airfoil_area: 0.10}
      - {id: s005,    speed_kmh: 200.0, iri: 3.5, airfoil_area: 0.05}
      - {id: s015,    speed_kmh: 200.0, iri: 3.5, airfoil_area: 0.15}
    tables:
      - {id: speed,     paper_table: V,   vary: speed_kmh,    conditions: [v150, nominal, v250]}
      - {id: roughness, paper_table: VI,  vary: iri,          conditions: [iri2, nominal, iri5]}
      - {id: area,      paper_table: VII, vary: airfoil_area, conditions: [s005, nominal, s015]}

  - id: full_car
    env_id: AeroFullCar-v0
    conditions:
      - {id: v150,    speed_kmh: 150.0, iri: 3.5, airfoil_area: 0.10}
      - {id: nominal, speed_kmh: 200.0, iri: 3.5, airfoil_area: 0.10}
      - {id: v250,    speed_kmh: 250.0, iri: 3.5, airfoil_area: 0.10}
      - {id: iri2,    speed_kmh: 200.0, iri: 2.0, airfoil_area: 0.10}
      - {id: iri5,    speed_kmh: 200.0, iri: 5.0, airfoil_area: 0.10}
      - {id: s005,    speed_kmh: 200.0, iri: 3.5, airfoil_area: 0.05}
      - {id: s015,    speed_kmh: 200.0, iri: 3.5, airfoil_area: 0.15}
    tables:
      - {id: speed,     paper_table: II,  vary: speed_kmh,    conditions: [v150, nominal, v250]}
      - {id: roughness, paper_table: III, vary: iri,          conditions: [iri2, nominal, iri5]}
      - {id: area,      paper_table: IV,  vary: airfoil_area, conditions: [s005, nominal, s015]}

# Opt-in references this suite runs (baselines.policies.SUITE_OPT_IN).
references: [mpc, clairvoyant, hinf-comfort]
