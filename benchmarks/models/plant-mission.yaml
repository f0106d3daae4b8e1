# yaml-language-server: $schema=../../geoplan/schema/mission.schema.json
# A mission over the two-parent plant model (plant.yaml), shaped like the Mars mission in
# cells: a 40 x 40 grid, 10 x 10 sub-cells per cell (0.04 plants per sub-cell: 4 per cell),
# a camera seeing 2.5 x 2 cells ahead (25 x 20 sub-cells, about 20 plants per view).
# A field robot pays for travel: every manoeuvre costs 5, a photo 1, so a budget of 100
# buys about 16 views, as many as a random Mars rollout makes (about 15).
# Used by benchmarks/bench_mcts.py and tests/test_rollout_cluster.py.
geoplan-mission: 1
name: plant-field
description: a rover with a camera over a 40 x 40 field of the plant benchmark model
knowledge: plant.yaml

grid:
  rows: 40
  cols: 40
  subgrid: 10

rover:
  start: random
  motions:
    forward: {turn: 0, advance: 1, cost: 5}
    right90: {turn: -2, cost: 5}
    right45: {turn: -1, cost: 5}
    left45: {turn: 1, cost: 5}
    left90: {turn: 2, cost: 5}

sensors:
  camera:
    reads: camera
    kind: footprint
    cost: 1
    footprint: {along: 25, across: 20, offset: 5}

budget: 100
