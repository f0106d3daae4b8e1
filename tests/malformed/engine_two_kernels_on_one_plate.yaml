# two kernels on one instance plate: the engine allows one
# expect: 21 | already has a kernel | remove the kernel of 'S'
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
    parents: [L]
    kernel: {parent: L, sigma: 1.0, radius: 1}
    cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}
  S:
    plate: rock
    states: [x, y]
    parents: [L]
    kernel: {parent: L, sigma: 1.0, radius: 1}
    cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}
