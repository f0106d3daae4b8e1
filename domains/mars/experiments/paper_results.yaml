# Published numbers of the simulation study, kept as data to compare against (never as
# targets): A. Arora, R. Fitch, S. Sukkarieh, "An Approach to Autonomous Science by Modeling
# Geological Knowledge in a Bayesian Framework", IROS 2017 (arXiv:1703.03146), Section V,
# Table I (information gain) and Table II (accuracy score: the sum over the 1,600 cells of
# the belief in the true class).  Each entry: [mean, standard deviation] over 50 trials.
# Costs: camera 1, UV 8.  MCTS: Cp = 0.1; Greedy: 20 samples per action.
geoplan-reference: 1
source: Arora, Fitch & Sukkarieh, IROS 2017, Section V, Tables I and II
trials: 50
metrics:
  information_gain:
    Random:   {50: [103.67, 18.68], 70: [114.03, 17.87], 100: [130.99, 18.29]}
    Fixed:    {50: [109.06, 18.48], 70: [134.82, 20.38], 100: [157.38, 17.24]}
    Greedy:   {50: [176.34, 25.76], 70: [192.44, 32.76], 100: [231.55, 49.57]}
    MCTS-50:  {50: [166.56, 38.20], 70: [202.55, 39.63], 100: [243.59, 53.45]}
    MCTS-100: {50: [193.63, 39.76], 70: [203.36, 40.11], 100: [256.65, 50.80]}
  accuracy:
    Random:   {50: [391.84, 15.41], 70: [397.22, 16.64], 100: [402.12, 19.75]}
    Fixed:    {50: [389.62, 16.27], 70: [402.55, 17.27], 100: [412.47, 18.27]}
    Greedy:   {50: [426.10, 20.80], 70: [436.78, 18.61], 100: [451.95, 30.15]}
    MCTS-50:  {50: [423.29, 24.85], 70: [444.47, 26.27], 100: [460.02, 36.44]}
    MCTS-100: {50: [436.35, 27.58], 70: [445.21, 24.94], 100: [466.22, 29.48]}
