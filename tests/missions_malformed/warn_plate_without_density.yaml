# a plate without a density: the simulated world holds no plants
# warn: 5 | plate 'plant' of the knowledge file has no density | sensor 'camera' will never see one | density: {probability
geoplan-mission: 1
name: broken
knowledge: knowledge/no_density.yaml  # <- here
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
  uv: {reads: probe, kind: local, cost: 8}
budget: 20
