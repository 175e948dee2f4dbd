# Fly home -> clinic -> home in a world with a wall across the leg: no via points.
name: wall
world: ../worlds/wall.yaml
vehicle: {altitude_m: 1.5, speed_mps: 0.5}
perception: {detector: oracle}
steps:
  - takeoff
  - goto: clinic
  - rtl
