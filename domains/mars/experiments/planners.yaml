# The planner comparison of docs/planners.md: the paper's Greedy, the stronger Greedy and the
# non-myopic look-ahead planner, 50 paired seeds at the paper's budgets.  Run:
#   geoplan experiment domains/mars/experiments/planners.yaml -o out/planners --workers 2
#   geoplan report out/planners
geoplan-experiment: 1
name: planners
description: >-
  The paper's Greedy (20 Python samples per action) against greedy_plus (duplicate views
  read once, exact local gains, 32 compiled common-random-number samples per view) and
  lookahead (information rate of the best 1 + 2 step path), 50 paired seeds at budgets
  50, 70 and 100 on the Mars pack.
pack: ..

policies:
  Greedy: {planner: greedy, options: {samples: 20}}
  GreedyPlus: {planner: greedy_plus, options: {samples: 32}}
  Lookahead: {planner: lookahead, options: {samples: 32, depth: 2}}

budgets: [50, 70, 100]
trials: 50
seed: 0
