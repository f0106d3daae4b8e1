# a target on an instance plate: targets live on the cell plate
# expect: 14 | target 'R' lives on plate 'rock' | cell plate
geoplan: 1
domain: {name: tiny, version: "1.0"}
plates:
  rock:
    inside: cell
    density: {probability: 0.05}
variables:
  L: {role: target, states: [a, b], prior: [0.5, 0.5]}
  R:
    plate: rock
    states: [x, y]
    role: target
    parents: [L]
    cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}
