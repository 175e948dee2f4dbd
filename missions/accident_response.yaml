# Handover: fetch a first-aid kit from the doctor at the hospital and bring it to the victim.
name: accident_response
world: worlds/accident_response.yaml     # the dry run's simulated hall
vehicle:
  altitude_m: 1.5
  speed_mps: 0.3
safety:
  standoff_m: 1.0
  max_speed_mps: 1.0
  min_battery_pct: 30
  link_timeout_s: 2.0
  # geofence: the world's arena (give north_min_m ... ceiling_m to fence a real flight)
planner:
  kind: diffusion       # the shipped model; A* on the depth floor replaces a plan that would collide
  replan_period_s: 2.0
perception:
  detector: yolo        # the shipped person detector, perception/weights/yolo11n_person.onnx
  confidence_min: 0.3
  coast_s: 8.0
  match_radius_m: 5.0   # the victim lies about 3 m from the reported site, and the position estimate drifts
steps:
  - takeoff
  - goto: hospital
  - find: {role: doctor, near: hospital, timeout_s: 60}
  - approach: {target: doctor}
  - grip: grab
  - goto: accident      # round the partition wall, the pillars and the crates: planned on what the camera shows
  - find: {role: victim, near: accident, timeout_s: 60}
  - approach: {target: victim}
  - grip: release
  - rtl                 # home on a planned route, and land there
