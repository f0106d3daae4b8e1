# yaml-language-server: $schema=../../geoplan/schema/mission.schema.json
# The analog experiment of Arora, Fitch & Sukkarieh (IROS 2017), Section VI: the rover
# Continuum in the MAAS Mars Lab. Where each number comes from: domains/mars_lab/README.md
geoplan-mission: 1
name: mars-lab
description: >-
  The 20 m x 7 m yard as 11 x 38 = 418 location cells of 0.58 m (2 cm rock grid), three
  location types, non-traversable rocks with concave pockets, five lab motions x two
  sensors, camera 1 and UV 5, budget 30.
knowledge: knowledge.yaml

grid:
  rows: 11             # across the yard (7 m)
  cols: 38             # along the yard (20 m)
  subgrid: 29          # 2 cm rock-grid sub-cells: 29 x 2 cm = 0.58 m a cell

truth:
  regions: {rows: 11, cols: 13}   # three bands across the yard, one location type each

rover:
  start: random
  motions:             # the lab's action set: forward, diagonal -45/+45, rotations -90/+90
    forward: {advance: 1}
    diag_left: {turn: 1, advance: 1}
    diag_right: {turn: -1, advance: 1}
    left90: {turn: 2}
    right90: {turn: -2}

sensors:
  camera:
    reads: camera
    kind: footprint
    cost: 1
    footprint:
      along: 72        # 1.44 m along the heading: Mars's 2.5 cells ...
      across: 58       # ... by 2 cells (1.16 m), centred
      offset: 15       # from the front edge of the rover's cell
    detection: 0.9     # segmentation misses rocks that look like the ground
  uv:
    reads: uv
    kind: local
    cost: 5

budget: 30

# The occupancy map given to the rover before the mission: non-traversable rocks (#), as
# [x, y] = [column, row]. Pockets open on one side, as in the real yard:
  #   ......................................
  #   ...##.........#####...........##......
  #   ...#..........#...#...........#.......
  #   ...#.###......#...............#...##..
  #   .....#.#..........#.......##..###..#..
  #   .....#.#.....#....#........#.......#..
  #   .......#.....######........#.###...#..
  #   .##........................#...#......
  #   ..#.......##.......####........#...#..
  #   ..###.....#...........#............##.
  #   ......................#...............
#
obstacles: [
  [3, 1], [4, 1], [14, 1], [15, 1], [16, 1], [17, 1], [18, 1], [30, 1], [31, 1],
  [3, 2], [14, 2], [18, 2], [30, 2],
  [3, 3], [5, 3], [6, 3], [7, 3], [14, 3], [30, 3], [34, 3], [35, 3],
  [5, 4], [7, 4], [18, 4], [26, 4], [27, 4], [30, 4], [31, 4], [32, 4], [35, 4],
  [5, 5], [7, 5], [13, 5], [18, 5], [27, 5], [35, 5],
  [7, 6], [13, 6], [14, 6], [15, 6], [16, 6], [17, 6], [18, 6], [27, 6], [29, 6], [30, 6], [31, 6], [35, 6],
  [1, 7], [2, 7], [27, 7], [31, 7],
  [2, 8], [10, 8], [11, 8], [19, 8], [20, 8], [21, 8], [22, 8], [31, 8], [35, 8],
  [2, 9], [3, 9], [4, 9], [10, 9], [22, 9], [35, 9], [36, 9],
  [22, 10]
]

fixed:
  # the five-stage pattern of the simulation study (domains/mars/mission.yaml)
  motions:
    stay: {turn: 0}
    turn180: {turn: 4}
  pattern:
    - [stay, camera]
    - [left90, camera]
    - [turn180, camera]
    - [left90, uv]
    - [forward, none]
