# yaml-language-server: $schema=../../knowledge/schema/knowledge.schema.json
# Land cover of a survey area, mapped by a drone from a wide multispectral camera and a narrow
# lidar. Where each number comes from: domains/remote_sensing/README.md
geoplan: 1
domain:
  name: remote_sensing
  version: 1.0.0
  description: >-
    Land cover class of each 30 m x 30 m cell, inferred from its greenness and wetness
    indices (read for many cells at once by a wide, noisy multispectral camera) and from
    its canopy height (read for one cell at a time by a narrow, precise, costly lidar).
  authors: [geoplan developers]
  references:
    - "J. W. Rouse, R. H. Haas, J. A. Schell, D. W. Deering. Monitoring vegetation systems in
      the Great Plains with ERTS. NASA SP-351 (1974) 309-317."
    - "S. K. McFeeters. The use of the Normalized Difference Water Index (NDWI) in the
      delineation of open water features. Int. J. Remote Sens. 17 (1996) 1425-1432."
    - "J. R. Anderson, E. E. Hardy, J. T. Roach, R. E. Witmer. A land use and land cover
      classification system for use with remote sensor data. USGS Prof. Paper 964 (1976)."

plates:
  cell:
    description: one 30 m x 30 m cell (a Landsat pixel)

variables:
  C:
    description: land cover of the cell, the variable of scientific interest
    role: target
    states:
      water: open water
      built: roads, roofs and bare ground
      crop: cultivated fields
      grass: pasture and grassland
      forest: trees
    prior: {water: 0.1, built: 0.15, crop: 0.3, grass: 0.25, forest: 0.2}

  G:
    description: greenness of the cell (NDVI class)
    states:
      low: NDVI below 0.2 (water, bare ground, roofs)
      mid: NDVI 0.2 to 0.5 (sparse or senescent vegetation)
      high: NDVI above 0.5 (dense green vegetation)
    parents: [C]
    # radius-1 window (3 x 3 cells), sigma 0.5 cells: mixed pixels at the edges of a patch
    kernel: {parent: C, type: gaussian, sigma: 0.5, radius: 1}
    cpt:
      water:  {low: 0.9, mid: 0.08, high: 0.02}
      built:  {low: 0.7, mid: 0.25, high: 0.05}
      crop:   {low: 0.15, mid: 0.4, high: 0.45}
      grass:  {low: 0.1, mid: 0.55, high: 0.35}
      forest: {low: 0.03, mid: 0.17, high: 0.8}

  Wt:
    description: surface wetness of the cell (NDWI class)
    states:
      dry: NDWI below -0.3
      damp: NDWI -0.3 to 0
      water: NDWI above 0 (open water)
    parents: [C]
    kernel: {parent: C, type: gaussian, sigma: 0.5, radius: 1}
    cpt:
      water:  {dry: 0.03, damp: 0.12, water: 0.85}
      built:  {dry: 0.6, damp: 0.35, water: 0.05}
      crop:   {dry: 0.45, damp: 0.5, water: 0.05}
      grass:  {dry: 0.5, damp: 0.45, water: 0.05}
      forest: {dry: 0.55, damp: 0.4, water: 0.05}

  H:
    description: height of what stands on the cell (vegetation or buildings)
    states:
      flat: below 0.5 m
      low: 0.5 m to 5 m
      tall: above 5 m
    parents: [C]
    cpt:
      water:  {flat: 0.97, low: 0.02, tall: 0.01}
      built:  {flat: 0.4, low: 0.35, tall: 0.25}
      crop:   {flat: 0.35, low: 0.6, tall: 0.05}
      grass:  {flat: 0.85, low: 0.13, tall: 0.02}
      forest: {flat: 0.03, low: 0.12, tall: 0.85}

sensors:
  multispectral:
    description: wide multispectral camera; a greenness and a wetness class for every cell in view
    readings:
      Y_ndvi:
        measures: G
        cpt:
          low:  {low: 0.75, mid: 0.2, high: 0.05}
          mid:  {low: 0.15, mid: 0.7, high: 0.15}
          high: {low: 0.05, mid: 0.2, high: 0.75}
      Y_ndwi:
        measures: Wt
        cpt:
          dry:   {dry: 0.75, damp: 0.2, water: 0.05}
          damp:  {dry: 0.2, damp: 0.7, water: 0.1}
          water: {dry: 0.05, damp: 0.15, water: 0.8}
  lidar:
    description: narrow lidar profiler; the height class of the cell under its beam
    readings:
      Y_height:
        measures: H
        cpt:
          flat: {flat: 0.96, low: 0.03, tall: 0.01}
          low:  {flat: 0.03, low: 0.94, tall: 0.03}
          tall: {flat: 0.01, low: 0.03, tall: 0.96}
