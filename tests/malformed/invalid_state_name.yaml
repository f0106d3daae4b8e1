# a state name ending in a space (the rest of any text YAML can quote is a valid state name)
# expect: 15 | state 'a ' of 'L' is not a valid state name
geoplan: 1
domain:
  name: tiny
  version: "1.0"
plates:
  rock:
    inside: cell
    density:
      probability: 0.05
variables:
  L:
    role: target
    states: [dry, "a "]  # <- here
    prior: {dry: 0.6, wet: 0.4}
  B:
    states: [low, high]
    parents: [L]
    kernel: {parent: L, type: gaussian, sigma: 1.0, radius: 1}
    cpt:
      dry: {low: 0.7, high: 0.3}
      wet: {low: 0.2, high: 0.8}
  R:
    plate: rock
    states: [basalt, clay]
    parents: [L]
    cpt:
      dry: {basalt: 0.8, clay: 0.2}
      wet: {basalt: 0.3, clay: 0.7}
sensors:
  uv:
    readings:
      U:
        measures: B
        cpt:
          low: {low: 0.9, high: 0.1}
          high: {low: 0.1, high: 0.9}
