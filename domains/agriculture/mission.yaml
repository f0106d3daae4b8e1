# yaml-language-server: $schema=../../geoplan/schema/mission.schema.json
# A field robot mapping the productivity zones of a maize block. Where each number comes
# from: domains/agriculture/README.md; the format: docs/mission-format.md
geoplan-mission: 1
name: agriculture-paddock
description: >-
  A 30 m x 40 m block of a maize paddock as 15 x 20 cells of 2 m x 2 m, 20 cm sub-cells
  (one maize plant each at most); zones of 10 m x 10 m; a camera that misses one plant in
  ten, a soil probe six times as costly; driving costs budget.
knowledge: knowledge.yaml

grid:
  rows: 15
  cols: 20
  subgrid: 10          # 20 cm sub-cells in a 2 m cell

truth:
  regions: {rows: 5, cols: 5}     # management zones of 10 m x 10 m

rover:
  start: random
  motions:
    forward: {advance: 1, cost: 0.2}      # 2 m of driving
    left90: {turn: 2, cost: 0.1}          # a skid-steer turn on the spot
    right90: {turn: -2, cost: 0.1}

sensors:
  camera:
    reads: camera
    kind: footprint
    cost: 1
    footprint:
      along: 15        # 3 m ahead of the robot's centre ...
      across: 10       # ... by 2 m across
      offset: 5        # from the front edge of its cell
    detection: 0.9     # one plant in ten is missed (leaf overlap, shadow)
    false_detection: 0.002   # a weed taken for a plant now and then
  probe:
    reads: probe
    kind: local
    cost: 6

budget: 40

fixed:
  # a scouting pattern: look ahead, probe every other cell, drive on
  motions:
    stay: {turn: 0}
  pattern:
    - [stay, camera]
    - [forward, camera]
    - [stay, probe]
    - [forward, none]
