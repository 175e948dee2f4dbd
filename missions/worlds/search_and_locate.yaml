# Outdoor yard: the victim waits half hidden behind a hedge, then walks behind a tall bush
# (out of the camera's view for a while) and comes out on its far side.
# The vehicle flies at 1.5 m: the hedge and the mounds are lower and can be flown over;
# the tall bush (2.2 m) is flown around.
name: search_and_locate
environment: outdoor
floor: grass
arena:
  north_min: -2.0
  north_max: 28.0
  east_min: -10.0
  east_max: 10.0
  ceiling_m: 6.0
home_ned: [0.0, 0.0, 0.0]
sites:
  search_area: [12.0, 2.0]   # where the vehicle starts looking for the victim
obstacles:
  - type: cylinder           # a tree trunk
    centre_ne: [5.0, 1.5]
    radius_m: 0.25
    height_m: 4.0
    colour_rgb: [95, 70, 45]
  - type: box                # a garden shed
    centre_ne: [7.5, -5.0]
    size_m: [2.5, 2.0, 2.3]
    yaw_deg: 10
    colour_rgb: [150, 120, 90]
  - type: box                # a trailer on the way
    centre_ne: [10.0, 4.5]
    size_m: [2.0, 1.2, 1.3]
    yaw_deg: -15
    colour_rgb: [180, 50, 40]
  - type: cylinder           # a water tank
    centre_ne: [14.0, -2.0]
    radius_m: 0.6
    height_m: 1.8
    colour_rgb: [60, 110, 150]
occluders:
  - type: vegetation         # the hedge the victim crouches behind: hides the legs and body
    centre_ne: [16.2, 2.0]
    size_m: [0.9, 3.0, 1.2]
    yaw_deg: 5
  - type: vegetation         # the tall bush the victim walks behind
    centre_ne: [18.0, 6.8]
    size_m: [2.2, 2.4, 2.2]
  - type: hill               # a low mound by the path
    centre_ne: [9.0, -1.5]
    size_m: [3.0, 2.5, 0.6]
  - type: vegetation         # bushes along the west fence
    centre_ne: [22.0, -7.0]
    size_m: [3.0, 1.5, 1.4]
people:
  - name: victim
    role: victim
    position_ned: [17.6, 2.2]
    heading_deg: 190
    height_m: 1.7
    shirt_rgb: [230, 160, 30]
    trousers_rgb: [50, 60, 90]
    path_ned: [[19.6, 6.6], [18.6, 10.0]]
    speed_mps: 0.35
    start_s: 45.0
