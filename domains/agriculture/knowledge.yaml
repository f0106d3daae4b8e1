# yaml-language-server: $schema=../../knowledge/schema/knowledge.schema.json
# Soil condition of a maize paddock, mapped by a field robot from the plants it sees and a
# few soil probes. Where each number comes from: domains/agriculture/README.md
geoplan: 1
domain:
  name: agriculture
  version: 1.0.0
  description: >-
    Productivity zone of each 2 m x 2 m cell of a maize paddock, inferred from the plants
    growing in it (leaf colour and height, seen by a camera that misses some plants) and
    from soil nitrate and soil water (read by a costly soil probe). Soil nitrogen and soil
    water are latent cell variables between the zone and the plants.
  authors: [geoplan developers]
  references:
    - "F. R. Magdoff, D. Ross, J. Amadon. A soil test for nitrogen availability to corn.
      Soil Sci. Soc. Am. J. 48 (1984) 1301-1304."
    - "J. S. Schepers, D. D. Francis, M. Vigil, F. E. Below. Comparison of corn leaf nitrogen
      concentration and chlorophyll meter readings. Commun. Soil Sci. Plant Anal. 23 (1992)
      2173-2187."
    - "R. G. Allen, L. S. Pereira, D. Raes, M. Smith. Crop evapotranspiration. FAO Irrigation
      and Drainage Paper 56, Rome 1998."
    - "C. A. Cambardella et al. Field-scale variability of soil properties in central Iowa
      soils. Soil Sci. Soc. Am. J. 58 (1994) 1501-1511."

plates:
  cell:
    description: one 2 m x 2 m cell of the paddock (about 2.7 maize rows)
  plant:
    description: a maize plant growing in the cell
    inside: cell
    density:
      # P(one 20 cm x 20 cm sub-cell holds a plant), given the soil water of the cell.
      # 0.32 = 8 plants/m2 (80,000 plants/ha, a usual maize stand); a dry seedbed or a
      # waterlogged one loses part of the stand at emergence (README).
      given: W
      probability: {dry: 0.24, moist: 0.32, wet: 0.22}

variables:
  Z:
    description: productivity zone of the cell, the variable of scientific interest
    role: target
    states:
      low: light, shallow ground; little nitrogen and water held
      medium: the paddock's typical ground
      high: deep loam; nitrogen and water held well
    prior: {low: 0.3, medium: 0.4, high: 0.3}

  N:
    description: soil nitrate-N in the top 30 cm (late-spring nitrate test classes)
    states:
      deficient: below 10 mg/kg NO3-N
      marginal: 10 to 25 mg/kg NO3-N
      sufficient: above 25 mg/kg NO3-N
    parents: [Z]
    # radius-1 window (3 x 3 cells, 6 m x 6 m), sigma 0.6 cells: the own cell weighs 0.45
    kernel: {parent: Z, type: gaussian, sigma: 0.6, radius: 1}
    cpt:
      low:    {deficient: 0.75, marginal: 0.2, sufficient: 0.05}
      medium: {deficient: 0.15, marginal: 0.7, sufficient: 0.15}
      high:   {deficient: 0.05, marginal: 0.2, sufficient: 0.75}

  W:
    description: plant-available soil water in the root zone (FAO-56 depletion classes)
    states:
      dry: more than half of the available water used (crop water stress)
      moist: between field capacity and half depletion (no stress)
      wet: above field capacity (waterlogged)
    parents: [Z]
    kernel: {parent: Z, type: gaussian, sigma: 0.6, radius: 1}
    cpt:
      low:    {dry: 0.7, moist: 0.25, wet: 0.05}
      medium: {dry: 0.2, moist: 0.7, wet: 0.1}
      high:   {dry: 0.05, moist: 0.55, wet: 0.4}

  Leaf:
    description: greenness of the plant's upper leaves (chlorophyll-meter classes)
    plate: plant
    states: [yellow, pale, green]
    parents: [N, W]
    cpt:
      deficient:
        dry:   {yellow: 0.85, pale: 0.12, green: 0.03}
        moist: {yellow: 0.75, pale: 0.2, green: 0.05}
        wet:   {yellow: 0.8, pale: 0.15, green: 0.05}
      marginal:
        dry:   {yellow: 0.35, pale: 0.55, green: 0.1}
        moist: {yellow: 0.1, pale: 0.75, green: 0.15}
        wet:   {yellow: 0.25, pale: 0.6, green: 0.15}
      sufficient:
        dry:   {yellow: 0.1, pale: 0.5, green: 0.4}
        moist: {yellow: 0.03, pale: 0.12, green: 0.85}
        wet:   {yellow: 0.08, pale: 0.27, green: 0.65}

  Height:
    description: height of the plant relative to the paddock's well-grown plants
    plate: plant
    states:
      short: below 70 %
      medium: 70 % to 90 %
      tall: above 90 %
    parents: [N, W]
    cpt:
      deficient:
        dry:   {short: 0.85, medium: 0.12, tall: 0.03}
        moist: {short: 0.55, medium: 0.35, tall: 0.1}
        wet:   {short: 0.7, medium: 0.25, tall: 0.05}
      marginal:
        dry:   {short: 0.7, medium: 0.25, tall: 0.05}
        moist: {short: 0.15, medium: 0.65, tall: 0.2}
        wet:   {short: 0.35, medium: 0.5, tall: 0.15}
      sufficient:
        dry:   {short: 0.55, medium: 0.35, tall: 0.1}
        moist: {short: 0.03, medium: 0.22, tall: 0.75}
        wet:   {short: 0.2, medium: 0.45, tall: 0.35}

sensors:
  camera:
    description: downward RGB camera on a mast; a classifier grades each plant it finds
    readings:
      Y_leaf:
        measures: Leaf
        cpt:
          yellow: {yellow: 0.85, pale: 0.12, green: 0.03}
          pale:   {yellow: 0.1, pale: 0.8, green: 0.1}
          green:  {yellow: 0.03, pale: 0.12, green: 0.85}
      Y_height:
        measures: Height
        cpt:
          short:  {short: 0.75, medium: 0.2, tall: 0.05}
          medium: {short: 0.15, medium: 0.7, tall: 0.15}
          tall:   {short: 0.05, medium: 0.2, tall: 0.75}
  probe:
    description: soil probe pushed into the cell under the robot (nitrate electrode and moisture sensor)
    readings:
      Y_nitrate:
        measures: N
        cpt:
          deficient:  {deficient: 0.85, marginal: 0.13, sufficient: 0.02}
          marginal:   {deficient: 0.1, marginal: 0.8, sufficient: 0.1}
          sufficient: {deficient: 0.02, marginal: 0.13, sufficient: 0.85}
      Y_water:
        measures: W
        cpt:
          dry:   {dry: 0.9, moist: 0.08, wet: 0.02}
          moist: {dry: 0.07, moist: 0.86, wet: 0.07}
          wet:   {dry: 0.02, moist: 0.08, wet: 0.9}
