# AeroQuarterCar-v0 leaderboard suite, version 1: the paper's grid (Corno et al., Tables V-VII).
#
# This file is versioned and fixed.  aero_env/leaderboard.py records the sha256 of its content
# (canonical JSON of the parsed YAML, `description` and comments excluded) in SUITE_HASHES and
# refuses to run a file that declares `version: 1` with other content: any change to a condition,
# the seeds, the episode length, the rate, the metric convention, the quick settings or the
# tables is a new suite and needs a new version number (and a new entry in SUITE_HASHES).
# Suites with an unregistered version (your own studies) run, labelled "unregistered".
version: 1
name: paper-grid
description: >-
  The seven distinct conditions of the paper's quarter-car experiments: speed 150/200/250 km/h at
  IRI 3.5 m/km and S = 0.1 m^2; IRI 2/3.5/5 m/km at 200 km/h; airfoil area 0.05/0.1/0.15 m^2 at
  200 km/h.  Held-out road seeds (agents/seeds.py: leaderboard range 1_000_000 and up, never used
  by training or model selection), 20 roads x 60 s per condition, default control rate 200 Hz.

# Environment keywords shared by every condition (aero_env.config.make_config).
env:
  control_hz: 200.0
  physics_hz: 1000.0
  duration_s: 60.0
  metric_convention: H2   # |F|^2 of eq. (9) read as |H|^2 = integral of G_out/G_in (the project default)

# Road seeds: first .. first + count - 1; every condition and every policy drives the same roads.
seeds:
  first: 1000000
  count: 20

# `aero-bench leaderboard --quick`: fewer/shorter roads, the same grid.
quick:
  seed_count: 5
  duration_s: 20.0

# The normalised score: passive = 0, this policy = 1 (road-holding improvement averaged over the suite).
reference_policy: hinf-wheelhop

conditions:
  - {id: v150,    speed_kmh: 150.0, iri: 3.5, airfoil_area: 0.10}
  - {id: nominal, speed_kmh: 200.0, iri: 3.5, airfoil_area: 0.10}
  - {id: v250,    speed_kmh: 250.0, iri: 3.5, airfoil_area: 0.10}
  - {id: iri2,    speed_kmh: 200.0, iri: 2.0, airfoil_area: 0.10}
  - {id: iri5,    speed_kmh: 200.0, iri: 5.0, airfoil_area: 0.10}
  - {id: s005,    speed_kmh: 200.0, iri: 3.5, airfoil_area: 0.05}
  - {id: s015,    speed_kmh: 200.0, iri: 3.5, airfoil_area: 0.15}

# The paper's table layouts (and the panels of Figs. 9-11): one varied field, the others fixed.
tables:
  - {id: speed,     paper_table: V,   vary: speed_kmh,    conditions: [v150, nominal, v250]}
  - {id: roughness, paper_table: VI,  vary: iri,          conditions: [iri2, nominal, iri5]}
  - {id: area,      paper_table: VII, vary: airfoil_area, conditions: [s005, nominal, s015]}
