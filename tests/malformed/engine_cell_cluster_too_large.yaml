# the latent variables of one cell have too many joint states for an exact cluster
# expect: 18 | 8192 joint states | at most 4096
geoplan: 1
domain: {name: tiny, version: "1.0"}
variables:
  L: {role: target, states: [a, b], prior: [0.5, 0.5]}
  V0: {states: [a, b], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}}
  V1: {states: [a, b], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}}
  V2: {states: [a, b], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}}
  V3: {states: [a, b], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}}
  V4: {states: [a, b], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}}
  V5: {states: [a, b], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}}
  V6: {states: [a, b], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}}
  V7: {states: [a, b], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}}
  V8: {states: [a, b], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}}
  V9: {states: [a, b], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}}
  V10: {states: [a, b], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}}
  V11: {states: [a, b], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}}
