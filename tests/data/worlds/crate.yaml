# A person behind a waist-high crate: the approach must go round it, not hold in front of it.
name: crate
environment: indoor
arena: {north_min: -2.0, north_max: 14.0, east_min: -6.0, east_max: 6.0, ceiling_m: 4.0}
home_ned: [0.0, 0.0]
sites:
  clinic: [6.0, 0.0]
obstacles:
  - {type: box, centre_ne: [8.0, 0.0], size_m: [0.8, 2.0, 1.0]}
people:
  - {name: doctor, role: doctor, position_ned: [9.4, 0.0], heading_deg: 180, height_m: 1.75}
