"""One module per ``humandiffusion`` sub-command.

Each module defines ``NAME`` (the sub-command), ``HELP`` (one line), ``add_arguments(parser)``
and ``run(args) -> int`` (the exit code). Keep imports of heavy packages (torch, cv2) inside
``run`` so that ``humandiffusion --help`` and ``validate`` stay fast.
"""
