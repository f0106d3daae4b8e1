# yaml-language-server: $schema=../../geoplan/schema/mission.schema.json
# The simulated Mars mission of Arora, Fitch & Sukkarieh (IROS 2017), Section V.
# Conventions (axes, headings, footprints): docs/mission.md
geoplan-mission: 1
name: mars-simulation
description: >-
  A 40 x 40 location grid in 25 homogeneous regions of 8 x 8 cells, an 800 x 800 rock
  grid, a camera with a 50 x 40 footprint and a local UV sensor.
knowledge: knowledge.yaml

grid:
  rows: 40
  cols: 40
  subgrid: 20          # rock-grid sub-cells per cell side: 800 x 800 in all

truth:
  regions: {rows: 8, cols: 8}     # homogeneous regions; each class drawn from the prior of L

rover:
  start: random        # or {x: 3, y: 5, heading: 0}; headings 0 = east, counter-clockwise
  motions:             # turn first (45-degree steps, + = left), then advance cells
    forward: {turn: 0, advance: 1}
    right90: {turn: -2}
    right45: {turn: -1}
    left45: {turn: 1}
    left90: {turn: 2}

sensors:
  camera:
    reads: camera      # the knowledge file's sensor
    kind: footprint
    cost: 1
    footprint:
      along: 50        # sub-cells along the heading (the paper's 50)
      across: 40       # sub-cells across the heading, centred (the paper's 40)
      offset: 10       # the rectangle starts 10 sub-cells (half a cell) ahead of the rover's centre
    detection: 1.0     # probability that a rock in view is seen
    false_detection: 0.0
  uv:
    reads: uv
    kind: local        # reads the rover's own cell
    cost: 8

budget: 100

fixed:
  # The paper's five-stage pattern: camera forward, camera 90 degrees left, camera 90
  # degrees right, UV here, move forward.  It uses two motions of its own.
  motions:
    stay: {turn: 0}
    turn180: {turn: 4}
  pattern:
    - [stay, camera]
    - [left90, camera]
    - [turn180, camera]
    - [left90, uv]
    - [forward, none]
