"""Reading a flight's log directory back: ``humandiffusion inspect``.

- :mod:`~mission.inspect.logdir` opens a log directory (summary, status log, tlog, world);
- :mod:`~mission.inspect.history` reads the status log into changes and rebuilds any tick;
- :mod:`~mission.inspect.telemetry` reads the flown track out of the tlog;
- :mod:`~mission.inspect.episodes` finds the steps and the fallbacks taken;
- :mod:`~mission.inspect.report` and :mod:`~mission.inspect.treetext` write the text;
- :mod:`~mission.inspect.plot`, :mod:`~mission.inspect.html` and :mod:`~mission.inspect.btlog`
  write the map, the page with a timeline slider, and BehaviorTree.CPP's ``.btlog``.
"""
