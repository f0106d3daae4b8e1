# a footprint too small to hold the centre of any sub-cell
# expect: 17 | contains no sub-cell centre | zero area | at least 1 sub-cell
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
    footprint: {along: 0.3, across: 0.3, offset: 2.1}  # <- here
  uv: {reads: uv, kind: local, cost: 8}
budget: 20
