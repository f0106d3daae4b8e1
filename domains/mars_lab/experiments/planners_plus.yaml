# The stronger Greedy (greedy_plus) and the non-myopic lookahead beside the paper's Greedy,
# 20 paired trials, the budget of planners.yaml (docs/planners.md, "Other packs").  Run:
#   geoplan experiment mars_lab:planners_plus -o out/mars_lab_planners_plus
geoplan-experiment: 1
name: mars-lab-planners-plus
description: greedy, greedy_plus and lookahead on the mars_lab pack, 20 paired trials.
pack: ..
policies:
  Greedy: {planner: greedy, options: {samples: 20}}
  GreedyPlus: {planner: greedy_plus}
  Lookahead: {planner: lookahead}
budgets: [30]
trials: 20
seed: 0
