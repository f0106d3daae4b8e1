geoplan: 1
domain: {name: two-links, version: "1", description: "two link variables (T, Q), kernels of radius 1 and 2, a reading through a kernel, instances with and without a kernel parent, a density given T", authors: [geoplan tests]}
plates:
  cell: {description: a cell}
  obj:
    description: an object with a kernel parent
    inside: cell
    density: {given: T, probability: {a: 0.1, b: 0.3, c: 0.5}}
  obj2:
    description: an object without one
    inside: cell
    density: {probability: 0.2}
variables:
  T: {role: target, states: [a, b, c], prior: [0.3, 0.4, 0.3]}
  Q: {states: [u, v], prior: [0.6, 0.4]}
  X:
    states: [lo, hi]
    parents: [T]
    kernel: {parent: T, type: gaussian, sigma: 0.8, radius: 1}
    cpt: {a: [0.9, 0.1], b: [0.5, 0.5], c: [0.1, 0.9]}
  Y:
    states: [lo, hi]
    parents: [Q]
    kernel: {parent: Q, type: gaussian, sigma: 1.5, radius: 2}
    cpt: {u: [0.8, 0.2], v: [0.25, 0.75]}
  Zk:
    role: observable
    states: [n, y]
    parents: [T]
    kernel: {parent: T, type: gaussian, sigma: 0.6, radius: 1}
    cpt: {a: [0.9, 0.1], b: [0.4, 0.6], c: [0.15, 0.85]}
  I:
    plate: obj
    states: [p, q, r]
    parents: [T]
    kernel: {parent: T, type: gaussian, sigma: 1.0, radius: 1}
    cpt: {a: [0.7, 0.2, 0.1], b: [0.2, 0.6, 0.2], c: [0.0, 0.3, 0.7]}
  K:
    plate: obj2
    states: [s, t]
    parents: [Q]
    cpt: {u: [0.8, 0.2], v: [0.3, 0.7]}
sensors:
  s:
    readings:
      ZX:
        measures: X
        cpt: {lo: [0.85, 0.15], hi: [0.2, 0.8]}
      ZI:
        measures: I
        cpt: {p: [0.8, 0.1, 0.1], q: [0.1, 0.8, 0.1], r: [0.1, 0.1, 0.8]}
      ZK:
        measures: K
        cpt: {s: [0.9, 0.1], t: [0.2, 0.8]}
