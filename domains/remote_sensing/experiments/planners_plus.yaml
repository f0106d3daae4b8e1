# The stronger Greedy (greedy_plus) against the non-myopic lookahead (the paper's Greedy is in planners.yaml, same seeds),
# 20 paired trials, the budget of planners.yaml (docs/planners.md, "Other packs").  Run:
#   geoplan experiment remote_sensing:planners_plus -o out/remote_sensing_planners_plus
geoplan-experiment: 1
name: remote-sensing-planners-plus
description: greedy_plus and lookahead on the remote_sensing pack, 20 paired trials.
pack: ..
policies:
  GreedyPlus: {planner: greedy_plus}
  Lookahead: {planner: lookahead}
budgets: [30]
trials: 20
seed: 0
