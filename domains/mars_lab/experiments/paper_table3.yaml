# The published Table III of Arora, Fitch & Sukkarieh (IROS 2017), Section VI: the analog
# experiment in the MAAS Mars Lab, 10 trials per policy, budget 30 (camera 1, UV 5).
geoplan-reference: 1
source: Arora, Fitch & Sukkarieh, IROS 2017, Section VI, Table III (rover Continuum in the MAAS Mars Lab)
trials: 10
metrics:
  information_gain:
    Random: {30: [52.23, 11.76]}
    MCTS-50: {30: [59.17, 18.63]}
  accuracy:
    Random: {30: [161.89, 8.48]}
    MCTS-50: {30: [170.04, 10.66]}
