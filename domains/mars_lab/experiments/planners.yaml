# Every built-in planner on the Mars Lab pack: 4 policies x 20 seeded trials at budget 30.
#   geoplan experiment mars_lab:planners -o out/mars_lab_planners
geoplan-experiment: 1
name: mars-lab-planners
description: Information gain of greedy, mcts, random and fixed on the Mars Lab pack, 20 paired trials.
pack: ..
policies:
  Random: {planner: random}
  Fixed: {planner: fixed}
  Greedy: {planner: greedy, options: {samples: 20}}
  MCTS-50: {planner: mcts, options: {iterations: 50, cp: 0.1}}
budgets: [30]
trials: 20
seed: 0
