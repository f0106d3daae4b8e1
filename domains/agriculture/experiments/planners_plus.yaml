# The stronger Greedy (greedy_plus) and the non-myopic lookahead beside the paper's Greedy,
# 20 paired trials, the budget of planners.yaml (docs/planners.md, "Other packs").  Run:
#   geoplan experiment agriculture:planners_plus -o out/agriculture_planners_plus
geoplan-experiment: 1
name: agriculture-planners-plus
description: greedy, greedy_plus and lookahead on the agriculture pack, 20 paired trials.
pack: ..
policies:
  Greedy: {planner: greedy, options: {samples: 8}}
  GreedyPlus: {planner: greedy_plus}
  Lookahead: {planner: lookahead}
budgets: [15]
trials: 20
seed: 0
