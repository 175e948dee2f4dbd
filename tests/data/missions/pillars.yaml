# Fly home -> clinic -> home in a world with a pillars across the leg: no via points.
name: pillars
world: ../worlds/pillars.yaml
vehicle: {altitude_m: 1.5, speed_mps: 0.5}
perception: {detector: oracle}
steps:
  - takeoff
  - goto: clinic
  - rtl
