# a fixed pattern of turns without readings: free for ever
# expect: 23 | whole cycle of the fixed pattern (2 steps) costs nothing
geoplan-mission: 1
name: broken
knowledge: ../../domains/mars/knowledge.yaml
grid: {rows: 10, cols: 10, subgrid: 4}
rover:
  start: {x: 1, y: 2, heading: 0}
  motions:
    forward: {turn: 0, advance: 1}
    left90: {turn: 2}
sensors:
  camera:
    reads: camera
    kind: footprint
    cost: 1
    footprint: {along: 6, across: 4, offset: 2}
  uv: {reads: uv, kind: local, cost: 8}
budget: 20
fixed:
  motions:
    turn180: {turn: 4}
  pattern:  # <- here
    - [turn180, none]
    - [left90, none]
