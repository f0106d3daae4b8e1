# yaml-language-server: $schema=../../knowledge/schema/knowledge.schema.json
# plant.yaml with one change: the plants' density depends on the target S (soil status),
# so that every searched sub-cell is evidence about it. Used by benchmarks/bench_mcts.py
# and tests/test_rollout_cluster.py (compiled rollouts with a target-dependent density).
geoplan: 1
domain:
  name: plant-density
  version: 1.0.0
  description: >-
    Soil status of each field cell, inferred from the plants growing in it (leaf colour
    and height, seen by a camera); nitrogen and moisture are latent cell variables between.
  authors: [geoplan developers]

plates:
  cell:
    description: one field cell
  plant:
    description: a plant growing in the cell
    inside: cell
    density:
      # P(one sub-cell holds a plant) given the soil status: 3, 4 and 5 plants per cell on
      # average over 10 x 10 sub-cells. Unlike plant.yaml, bare ground is evidence here.
      given: S
      probability: {poor: 0.03, fair: 0.04, rich: 0.05}

variables:
  S:
    description: soil status of the cell, the variable of scientific interest
    role: target
    states: [poor, fair, rich]
    prior: {poor: 0.3, fair: 0.4, rich: 0.3}   # fair soil a little more common

  N:
    description: nitrogen available in the cell
    states: [low, mid, high]
    parents: [S]
    # radius-1 window (3 x 3 cells), sigma 0.6 cells: the own cell weighs about 0.5 inside
    kernel: {parent: S, type: gaussian, sigma: 0.6, radius: 1}
    cpt:
      poor: {low: 0.7, mid: 0.2, high: 0.1}    # poor soil: mostly low nitrogen
      fair: {low: 0.2, mid: 0.6, high: 0.2}    # fair soil: mostly mid
      rich: {low: 0.1, mid: 0.2, high: 0.7}    # rich soil: mostly high

  M:
    description: soil moisture of the cell
    states: [dry, moist, wet]
    parents: [S]
    kernel: {parent: S, type: gaussian, sigma: 0.6, radius: 1}   # same window as N
    cpt:
      poor: {dry: 0.6, moist: 0.3, wet: 0.1}   # poor soil drains: mostly dry
      fair: {dry: 0.3, moist: 0.5, wet: 0.2}   # fair soil: mostly moist
      rich: {dry: 0.1, moist: 0.4, wet: 0.5}   # rich soil holds water

  LeafColour:
    description: colour of the plant's leaves
    plate: plant
    states: [yellow, pale, green]
    parents: [N, M]
    cpt:                                       # P(LeafColour | N, M)
      low:
        dry:   {yellow: 0.8, pale: 0.15, green: 0.05}  # starved and dry: yellow
        moist: {yellow: 0.6, pale: 0.3, green: 0.1}    # starved: still mostly yellow
        wet:   {yellow: 0.5, pale: 0.35, green: 0.15}  # water does not replace nitrogen
      mid:
        dry:   {yellow: 0.4, pale: 0.45, green: 0.15}  # drought pales the leaves
        moist: {yellow: 0.15, pale: 0.55, green: 0.3}  # typical: pale to green
        wet:   {yellow: 0.1, pale: 0.5, green: 0.4}    # enough water: greener
      high:
        dry:   {yellow: 0.25, pale: 0.45, green: 0.3}  # nitrogen but no water
        moist: {yellow: 0.05, pale: 0.25, green: 0.7}  # well fed: green
        wet:   {yellow: 0.05, pale: 0.15, green: 0.8}  # best case: deep green

  Height:
    description: height of the plant
    plate: plant
    states: [short, medium, tall]
    parents: [N, M]
    cpt:                                       # P(Height | N, M)
      low:
        dry:   {short: 0.8, medium: 0.15, tall: 0.05}  # stunted
        moist: {short: 0.6, medium: 0.3, tall: 0.1}    # water helps a little
        wet:   {short: 0.45, medium: 0.4, tall: 0.15}  # water helps more
      mid:
        dry:   {short: 0.55, medium: 0.35, tall: 0.1}  # drought limits growth
        moist: {short: 0.2, medium: 0.6, tall: 0.2}    # typical: medium
        wet:   {short: 0.15, medium: 0.5, tall: 0.35}  # more water: taller
      high:
        dry:   {short: 0.4, medium: 0.4, tall: 0.2}    # drought still limits growth
        moist: {short: 0.1, medium: 0.4, tall: 0.5}    # well fed: tall
        wet:   {short: 0.05, medium: 0.3, tall: 0.65}  # best case: tallest

sensors:
  camera:
    description: field camera; a classifier labels each plant's leaf colour and height
    readings:
      Z_leaf:
        measures: LeafColour
        cpt:                                   # noisy: 80% right, confusions with neighbours
          yellow: {yellow: 0.8, pale: 0.15, green: 0.05}
          pale:   {yellow: 0.1, pale: 0.8, green: 0.1}
          green:  {yellow: 0.05, pale: 0.15, green: 0.8}
      Z_height:
        measures: Height
        cpt:                                   # noisier: heights are judged from one view
          short:  {short: 0.75, medium: 0.2, tall: 0.05}
          medium: {short: 0.15, medium: 0.7, tall: 0.15}
          tall:   {short: 0.05, medium: 0.2, tall: 0.75}
