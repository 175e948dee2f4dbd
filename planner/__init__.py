"""The HumanDiffusion planner: an image-conditioned diffusion model that draws a path from a start
pixel to a goal pixel, with A* as ground truth and as fallback.

Modules, in the order data flows:

- ``dataset``: first-person views of random worlds with A* ground truth, as ``.npz`` shards
- ``masks``: how start, goal and trajectory are drawn as 64×64 masks; the model's inputs
- ``schedule``: the squared-cosine noise schedule and ``q_sample``
- ``model``: the conditional UNet that predicts the clean mask x0
- ``train``: the x0 loss, EMA, checkpoints, resume, DDP
- ``sampling``: DDPM and few-step DDIM, both inpainting the start and goal
- ``denoisers`` / ``weights``: ONNX (OpenCV dnn) and torch back ends; saving and loading
- ``path_from_mask``: the trajectory probability → an ordered pixel path
- ``project`` / ``floor_grid`` / ``depth_astar``: pixels ↔ floor, collision checks, A* on depth
- ``astar``: 8-connected A* and taut shortcuts
- ``api``: ``Planner.plan(rgb, start_px, goal_px, depth_m=None, view=None) -> Plan``
- ``evaluate``: metrics and baselines on the test split
"""
