# Every built-in planner on the remote-sensing pack: 4 policies x 20 seeded trials at budget 30.
#   geoplan experiment remote_sensing:planners -o out/remote_sensing_planners
geoplan-experiment: 1
name: remote-sensing-planners
description: Information gain of greedy, mcts, random and fixed on the remote-sensing pack, 20 paired trials.
pack: ..
policies:
  Random: {planner: random}
  Fixed: {planner: fixed}
  Greedy: {planner: greedy, options: {samples: 10}}
  MCTS-30: {planner: mcts, options: {iterations: 30, cp: 0.1}}
budgets: [30]
trials: 20
seed: 0
