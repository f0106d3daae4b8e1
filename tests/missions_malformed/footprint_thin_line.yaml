# a long footprint too thin to hold the centre of any sub-cell: a line, not an area
# expect: 17 | (30 x 0.4 sub-cells, offset 2) contains no sub-cell centre at straight headings | zero area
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
    footprint: {along: 30, across: 0.4, offset: 2}  # <- here
  uv: {reads: uv, kind: local, cost: 8}
budget: 20
