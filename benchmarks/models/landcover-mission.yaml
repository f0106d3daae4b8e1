# yaml-language-server: $schema=../../geoplan/schema/mission.schema.json
# A small mission on the landcover benchmark model (no instances): a nadir camera whose
# footprint covers about 2 x 2 cells reads the greenness of each cell under it; a probe reads
# the land cover of the rover's own cell.  Used by benchmarks/docs_figures.py (docs/figures.md).
geoplan-mission: 1
name: landcover-survey
knowledge: landcover.yaml
grid: {rows: 16, cols: 16, subgrid: 4}
truth: {regions: {rows: 4, cols: 4}}
rover:
  start: {x: 3, y: 3, heading: 0}
  motions:
    forward: {turn: 0, advance: 1}
    right90: {turn: -2}
    left90: {turn: 2}
sensors:
  camera:
    reads: camera
    kind: footprint
    cost: 1
    footprint: {along: 8, across: 8, offset: 2}
    cell_coverage: fraction>=0.25
  probe: {reads: probe, kind: local, cost: 3}
budget: 40
