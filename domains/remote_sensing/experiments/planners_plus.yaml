# The stronger Greedy (greedy_plus) and the non-myopic lookahead beside the paper's Greedy,
# 20 paired trials, the budget of planners.yaml (docs/planners.md, "Other packs").  Run:
#   geoplan experiment remote_sensing:planners_plus -o out/remote_sensing_planners_plus
geoplan-experiment: 1
name: remote-sensing-planners-plus
description: greedy, greedy_plus and lookahead on the remote_sensing pack, 20 paired trials.
pack: ..
policies:
  Greedy: {planner: greedy, options: {samples: 10}}
  GreedyPlus: {planner: greedy_plus}
  Lookahead: {planner: lookahead}
budgets: [30]
trials: 20
seed: 0
