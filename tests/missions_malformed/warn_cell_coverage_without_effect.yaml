# a coverage rule on a camera that reads only rocks
# warn: 18 | cell_coverage of sensor 'camera' has no effect | reads no cell variable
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
    cell_coverage: centre  # <- here
  uv: {reads: uv, kind: local, cost: 8}
budget: 20
