# yaml-language-server: $schema=../../knowledge/schema/knowledge.schema.json
# Geological knowledge of a Mars rover (Arora, Fitch & Sukkarieh, IROS 2017, Fig. 2).
# Where each number comes from: domains/mars/README.md
geoplan: 1
domain:
  name: mars
  version: 1.1.0
  description: >-
    Location type of each patch of ground on Mars, inferred from the rocks lying on it
    (seen by the mast camera) and from UV-reflective material (read by a local UV sensor).
  authors: [geoplan developers]
  references:
    - "A. Arora, R. Fitch, S. Sukkarieh. An Approach to Autonomous Science by Modeling
      Geological Knowledge in a Bayesian Framework. IROS 2017 (arXiv:1703.03146)."

plates:
  cell:
    description: one location cell of the 40 x 40 grid
  rock:
    description: a rock lying in the location cell
    inside: cell
    density:
      # P(one rock-grid sub-cell holds a rock). With the mission's 20 x 20 sub-cells per
      # location cell, 0.005 gives 2 rocks per cell on average. It does not depend on L,
      # so that empty ground is not evidence (see README).
      probability: 0.005

variables:
  L:
    description: location type, the latent variable of scientific interest
    role: target
    states:
      desert: dry plain of wind-blown fines and lava flows
      riverbed: ancient fluvial channel
      crater: impact crater floor and ejecta
    prior: {desert: 0.34, riverbed: 0.33, crater: 0.33}

  B:
    description: UV-reflective material in the ground of the cell
    states: [low, medium, high]
    parents: [L]
    # the ground's minerals stay where they formed: the own cell weighs 0.985 (README)
    kernel: {parent: L, type: gaussian, sigma: 0.3, radius: 1}
    cpt:
      desert:   {low: 0.9, medium: 0.05, high: 0.05}
      riverbed: {low: 0.05, medium: 0.05, high: 0.9}
      crater:   {low: 0.05, medium: 0.9, high: 0.05}

  R:
    description: class of a rock
    plate: rock
    states:
      basalt: dark volcanic rock
      sedimentary: sandstone or conglomerate laid down by water
      breccia: impact breccia of angular fragments
    parents: [L]
    # rocks travel (ejecta, stream cobbles): the own cell weighs 0.204, each side 0.124 (README)
    kernel: {parent: L, type: gaussian, sigma: 1.0, radius: 1}
    cpt:
      desert:   {basalt: 0.75, sedimentary: 0.1, breccia: 0.15}
      riverbed: {basalt: 0.1, sedimentary: 0.8, breccia: 0.1}
      crater:   {basalt: 0.15, sedimentary: 0.1, breccia: 0.75}

  F_circularity:
    description: outline of the rock
    plate: rock
    states: [angular, subrounded, rounded]
    parents: [R]
    cpt:
      basalt:      {angular: 0.3, subrounded: 0.5, rounded: 0.2}
      sedimentary: {angular: 0.05, subrounded: 0.25, rounded: 0.7}
      breccia:     {angular: 0.75, subrounded: 0.2, rounded: 0.05}

  F_size:
    description: apparent size of the rock
    plate: rock
    states: [small, medium, large]
    parents: [R]
    cpt:
      basalt:      {small: 0.3, medium: 0.45, large: 0.25}
      sedimentary: {small: 0.6, medium: 0.3, large: 0.1}
      breccia:     {small: 0.1, medium: 0.3, large: 0.6}

  F_colour:
    description: tone of the rock surface
    plate: rock
    states: [dark, grey, light]
    parents: [R]
    cpt:
      basalt:      {dark: 0.75, grey: 0.2, light: 0.05}
      sedimentary: {dark: 0.05, grey: 0.25, light: 0.7}
      breccia:     {dark: 0.25, grey: 0.5, light: 0.25}

sensors:
  camera:
    description: mast camera; a classifier labels each rock's visual features
    readings:
      Z_circularity:
        measures: F_circularity
        cpt:
          angular:    {angular: 0.9, subrounded: 0.075, rounded: 0.025}
          subrounded: {angular: 0.075, subrounded: 0.85, rounded: 0.075}
          rounded:    {angular: 0.025, subrounded: 0.075, rounded: 0.9}
      Z_size:
        measures: F_size
        cpt:
          small:  {small: 0.9, medium: 0.075, large: 0.025}
          medium: {small: 0.075, medium: 0.85, large: 0.075}
          large:  {small: 0.025, medium: 0.075, large: 0.9}
      Z_colour:
        measures: F_colour
        cpt:
          dark:  {dark: 0.9, grey: 0.075, light: 0.025}
          grey:  {dark: 0.075, grey: 0.85, light: 0.075}
          light: {dark: 0.025, grey: 0.075, light: 0.9}
  uv:
    description: local UV spectrometer reading the ground under the rover (near-ideal, as the paper's)
    readings:
      U:
        measures: B
        cpt:
          low:    {low: 0.97, medium: 0.02, high: 0.01}
          medium: {low: 0.02, medium: 0.96, high: 0.02}
          high:   {low: 0.01, medium: 0.02, high: 0.97}
