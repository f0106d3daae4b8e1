# a coverage rule given as a number
# expect: 18 | cell_coverage must be text | number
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
    reads: uv
    kind: footprint
    cost: 1
    footprint: {along: 6, across: 4, offset: 2}
    cell_coverage: 0.5  # <- here
  uv: {reads: uv, kind: local, cost: 8}
budget: 20
