# One 3 m wall between home and the clinic: a straight leg runs through it.
name: wall
environment: indoor
arena: {north_min: -2.0, north_max: 14.0, east_min: -6.0, east_max: 6.0, ceiling_m: 4.0}
home_ned: [0.0, 0.0]
sites:
  clinic: [10.0, 0.5]
obstacles:
  - {type: box, centre_ne: [5.0, 0.0], size_m: [0.3, 5.0, 3.0]}
