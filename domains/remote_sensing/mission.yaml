# yaml-language-server: $schema=../../geoplan/schema/mission.schema.json
# A drone mapping land cover. Where each number comes from: domains/remote_sensing/README.md;
# the format: docs/mission-format.md
geoplan-mission: 1
name: remote-sensing-survey
description: >-
  A 1.8 km x 1.8 km survey area as 60 x 60 cells of 30 m; land-cover patches of 10 x 10
  cells; a wide multispectral camera (5 x 5 cells, noisy), a narrow lidar (one cell,
  precise, four times as costly); flying costs budget, a long leg less per cell.
knowledge: knowledge.yaml

grid:
  rows: 60
  cols: 60
  subgrid: 4           # 7.5 m sub-cells: the footprints' geometry

truth:
  regions: {rows: 10, cols: 10}   # 36 homogeneous patches of 300 m x 300 m

rover:
  start: random
  motions:
    forward: {advance: 1, cost: 0.2}     # 30 m
    leg: {advance: 5, cost: 0.6}         # 150 m at cruise speed, cheaper per cell
    left45: {turn: 1, advance: 1, cost: 0.3}
    right45: {turn: -1, advance: 1, cost: 0.3}
    left90: {turn: 2, advance: 1, cost: 0.4}
    right90: {turn: -2, advance: 1, cost: 0.4}

sensors:
  multispectral:
    reads: multispectral
    kind: footprint
    cost: 1
    footprint:
      along: 20        # 150 m (5 cells) along the track ...
      across: 20       # ... by 150 m across, centred under the drone
      offset: -10
    cell_coverage: fraction>=0.5
  lidar:
    reads: lidar
    kind: footprint
    cost: 4
    footprint:
      along: 4         # one cell under the drone
      across: 4
      offset: -2
    cell_coverage: centre

budget: 40

fixed:
  # a lawn-mower survey: image, fly a leg, profile, fly a leg
  pattern:
    - [leg, multispectral]
    - [forward, lidar]
    - [leg, multispectral]
    - [left90, multispectral]
    - [left90, none]
