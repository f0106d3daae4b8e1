# Every built-in planner on the agriculture pack: 4 policies x 20 seeded trials at budget 20.
#   geoplan experiment agriculture:planners -o out/agriculture_planners
geoplan-experiment: 1
name: agriculture-planners
description: Information gain of greedy, mcts, random and fixed on the agriculture pack, 20 paired trials.
pack: ..
policies:
  Random: {planner: random}
  Fixed: {planner: fixed}
  Greedy: {planner: greedy, options: {samples: 10}}
  MCTS-20: {planner: mcts, options: {iterations: 20, cp: 0.1}}
budgets: [20]
trials: 20
seed: 0
