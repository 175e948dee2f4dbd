"""The HumanDiffusion planner: an image-conditioned diffusion model that draws a path from a start
pixel to a goal pixel, with A* as ground truth and as fallback.

Modules, in the order data flows:

- ``dataset``: first-person views of random worlds with A* ground truth, as ``.npz`` shards
- ``masks``: how start, goal and trajectory are drawn as 64×64 masks; the model's inputs
- ``schedule``: the squared-cosine noise schedule, ``q_sample`` and the step features (numpy)
- ``model``: the conditional UNet that predicts the clean mask x0
- ``train``: the x0 loss, EMA, checkpoints, resume, DDP
- ``sampling``: DDPM and few-step DDIM, both inpainting the start and goal (numpy)
- ``denoisers`` / ``weights``: the ONNX network on OpenCV dnn; where the weights are and their description
- ``torch_backend``: the torch denoiser, saving, loading and ONNX export (training's side)
- ``path_from_mask``: the trajectory probability → an ordered pixel path
- ``project`` / ``floor_grid`` / ``depth_astar``: pixels ↔ floor, collision checks, A* on depth
- ``grid_path``: 8-connected shortest paths (Dijkstra) and taut shortcuts
- ``api``: ``Planner.plan(rgb, start_px, goal_px, depth_m=None, view=None) -> Plan``
- ``evaluate``: metrics and baselines on the test split

The runtime (``api`` and everything it imports) needs numpy, scipy and OpenCV, not torch; torch
is for ``model``, ``train`` and ``torch_backend`` (the ``train`` extra).
"""
