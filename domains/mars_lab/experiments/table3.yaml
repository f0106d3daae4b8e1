# The paper's Table III (Section VI): Random and MCTS-50 in the Mars Lab, 10 trials each at
# budget 30, plus Greedy, which the paper tried and dropped because it got stuck in the
# concave pockets of the occupancy map. 3 policies x 10 trials = 30 missions. Run:
#   geoplan experiment mars_lab:table3 -o out/table3
# Report: out/table3/report.md; compared with the paper in docs/reproduction.md, "Table III".
geoplan-experiment: 1
name: table3
description: >-
  The paper's Table III: information gain and accuracy score of Random and MCTS-50 (plus
  Greedy) at budget 30, 10 seeded trials each, on the Mars Lab pack.
pack: ..
reference: paper_table3.yaml

policies:
  Random: {planner: random}
  MCTS-50: {planner: mcts, options: {iterations: 50, cp: 0.1}}
  Greedy: {planner: greedy, options: {samples: 20}}

budgets: [30]
trials: 10
seed: 0
