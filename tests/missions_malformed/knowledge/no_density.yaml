# A knowledge file whose instance plate has no density (used by the mission corpus)
geoplan: 1
domain:
  name: no-density
  version: "1.0"
  description: plants in a paddock, with no density given for the plant plate
plates:
  cell:
    description: one cell of the paddock
  plant:
    description: a plant in the cell
    inside: cell
variables:
  N:
    description: nitrogen status of the soil
    role: target
    states: [low, high]
    prior: {low: 0.5, high: 0.5}
  C:
    description: leaf colour of a plant
    plate: plant
    states: [pale, green]
    parents: [N]
    cpt:
      low:  {pale: 0.8, green: 0.2}
      high: {pale: 0.2, green: 0.8}
  M:
    description: soil moisture in the cell
    states: [dry, wet]
    parents: [N]
    cpt:
      low:  {dry: 0.6, wet: 0.4}
      high: {dry: 0.4, wet: 0.6}
sensors:
  camera:
    description: a camera that classifies leaf colour
    readings:
      Z_colour:
        measures: C
        cpt:
          pale:  {pale: 0.9, green: 0.1}
          green: {pale: 0.1, green: 0.9}
  probe:
    description: a soil probe
    readings:
      Z_moisture:
        measures: M
        cpt:
          dry: {dry: 0.95, wet: 0.05}
          wet: {dry: 0.05, wet: 0.95}
