# a density given a reading: readings are taken by sensors, not part of the ground
# expect: 9 | is given 'Y', a reading | latent variable of the cell plate
geoplan: 1
domain: {name: tiny, version: "1.0"}
plates:
  rock:
    inside: cell
    density:
      given: Y
      probability: {a: 0.1, b: 0.2}
variables:
  L: {role: target, states: [a, b], prior: [0.5, 0.5]}
  Y: {role: observable, states: [a, b], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}}
  R: {plate: rock, states: [x, y], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}}
