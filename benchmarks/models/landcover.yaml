# yaml-language-server: $schema=../../knowledge/schema/knowledge.schema.json
# Benchmark model of another shape than Mars: no instances; a wide-footprint camera reads a
# cell variable (the greenness of every cell under its footprint, e.g. 2 x 2 cells) and a
# precise, expensive probe reads the target of the cell it stands on.
# Used by benchmarks/measure_accuracy.py and tests/test_engine_accuracy.py; the numbers
# are illustrative, not taken from remote-sensing data.
geoplan: 1
domain:
  name: landcover
  version: 1.0.0
  description: >-
    Land cover of each cell, inferred from its greenness (read by a wide nadir camera)
    and from a few precise ground probes.
  authors: [geoplan developers]

plates:
  cell:
    description: one land cell

variables:
  C:
    description: land cover of the cell, the variable of scientific interest
    role: target
    states: [water, bare, crop, forest]
    prior: {water: 0.15, bare: 0.25, crop: 0.35, forest: 0.25}   # crop land most common

  G:
    description: greenness (vegetation index) of the cell
    states: [low, mid, high]
    parents: [C]
    # radius-1 window (3 x 3 cells), sigma 0.6 cells: greenness bleeds from the neighbours
    kernel: {parent: C, type: gaussian, sigma: 0.6, radius: 1}
    cpt:
      water:  {low: 0.85, mid: 0.1, high: 0.05}   # open water: hardly green
      bare:   {low: 0.7, mid: 0.25, high: 0.05}   # bare soil: low, like water
      crop:   {low: 0.15, mid: 0.5, high: 0.35}   # crops: mid, high in season
      forest: {low: 0.05, mid: 0.25, high: 0.7}   # forest: mostly high

sensors:
  camera:
    description: wide nadir camera; one greenness reading per cell under its footprint
    readings:
      Z_green:
        measures: G
        cpt:                                       # 80% right, neighbours confused
          low:  {low: 0.8, mid: 0.15, high: 0.05}
          mid:  {low: 0.15, mid: 0.7, high: 0.15}
          high: {low: 0.05, mid: 0.15, high: 0.8}
  probe:
    description: precise, expensive ground probe naming the land cover of its own cell
    readings:
      Z_cover:
        measures: C
        cpt:                                       # 94% right, errors spread evenly
          water:  {water: 0.94, bare: 0.02, crop: 0.02, forest: 0.02}
          bare:   {water: 0.02, bare: 0.94, crop: 0.02, forest: 0.02}
          crop:   {water: 0.02, bare: 0.02, crop: 0.94, forest: 0.02}
          forest: {water: 0.02, bare: 0.02, crop: 0.02, forest: 0.94}
