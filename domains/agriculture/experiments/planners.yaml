# Every built-in planner on the agriculture pack: 4 policies x 20 seeded trials at budget 15.
#   geoplan experiment agriculture:planners -o out/agriculture_planners
geoplan-experiment: 1
name: agriculture-planners
description: Information gain of greedy, mcts, random and fixed on the agriculture pack, 20 paired trials.
pack: ..
policies:
  Random: {planner: random}
  Fixed: {planner: fixed}
  Greedy: {planner: greedy, options: {samples: 8}}
  MCTS-10: {planner: mcts, options: {iterations: 10, cp: 0.1}}
budgets: [15]
trials: 20
seed: 0
