# every cell is an obstacle: nowhere to start
# expect: 20 | every cell is an obstacle | leave at least one cell free
geoplan-mission: 1
name: broken
knowledge: ../../domains/mars/knowledge.yaml
grid: {rows: 1, cols: 2, subgrid: 4}
rover:
  start: random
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
obstacles: [[0, 0], [1, 0]]  # <- here
