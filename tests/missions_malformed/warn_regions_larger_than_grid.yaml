# truth regions larger than the grid: the map is one class
# warn: 7 | truth regions of 12 x 4 cells are larger than the grid (10 x 10 cells) | one region
geoplan-mission: 1
name: broken
knowledge: ../../domains/mars/knowledge.yaml
grid: {rows: 10, cols: 10, subgrid: 4}
truth: {regions: {rows: 12, cols: 4}}  # <- here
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
