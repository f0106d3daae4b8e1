# The simulation study of Arora, Fitch & Sukkarieh (IROS 2017), Section V: Tables I and II.
# 5 policies x 3 budgets x 50 trials = 750 missions.  Run:
#   geoplan experiment mars:paper_tables -o out/paper_tables
# Report: out/paper_tables/report.md (docs/experiments.md, docs/reproduction.md).
geoplan-experiment: 1
name: paper-tables
description: >-
  The paper's Tables I and II: information gain and accuracy score of five policies at
  sensing budgets 50, 70 and 100, 50 seeded trials each, on the Mars pack.
pack: ..                          # the Mars pack (this file's parent folder)
reference: paper_results.yaml     # the published means and standard deviations

policies:
  Random: {planner: random}       # a uniform choice among the available actions
  Fixed: {planner: fixed}         # the five-stage pattern of mission.yaml
  Greedy:                         # expected information gain per cost, 20 samples per action
    planner: greedy
    options: {samples: 20}
  MCTS-50:                        # UCT, 50 iterations per decision, Cp = 0.1, random rollouts
    planner: mcts
    options: {iterations: 50, cp: 0.1}
  MCTS-100:
    planner: mcts
    options: {iterations: 100, cp: 0.1}

budgets: [50, 70, 100]
trials: 50
seed: 0
