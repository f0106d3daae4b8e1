# motions that cost more than the budget: nothing is affordable
# expect: 19 | budget 2 affords no action | costs 6
geoplan-mission: 1
name: broken
knowledge: ../../domains/mars/knowledge.yaml
grid: {rows: 10, cols: 10, subgrid: 4}
rover:
  start: {x: 1, y: 2, heading: 0}
  motions:
    forward: {turn: 0, advance: 1, cost: 5}
    left90: {turn: 2, cost: 5}
sensors:
  camera:
    reads: camera
    kind: footprint
    cost: 1
    footprint: {along: 6, across: 4, offset: 2}
  uv: {reads: uv, kind: local, cost: 8}
budget: 2  # <- here
