# Three pillars on the leg from home to the clinic.
name: pillars
environment: indoor
arena: {north_min: -2.0, north_max: 16.0, east_min: -6.0, east_max: 6.0, ceiling_m: 4.0}
home_ned: [0.0, 0.0]
sites:
  clinic: [12.0, 0.0]
obstacles:
  - {type: cylinder, centre_ne: [3.5, 0.1], radius_m: 0.4, height_m: 4.0}
  - {type: cylinder, centre_ne: [6.5, -0.2], radius_m: 0.4, height_m: 4.0}
  - {type: cylinder, centre_ne: [9.0, 0.15], radius_m: 0.4, height_m: 4.0}
