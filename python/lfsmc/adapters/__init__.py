"""lfsmc's controllers in other tools (docs/integration.md), each an optional extra:

- :mod:`lfsmc.adapters.irsim`: lfsmc's controllers drive IR-SIM's robots in IR-SIM's own
  loop, or lfsmc's loop moves them while IR-SIM draws, detects collisions and senses
  (``pip install ".[irsim]"``);
- :mod:`lfsmc.adapters.control`: the laws and the unicycle plant as discrete
  python-control systems (``pip install ".[control]"``).

Importing this package imports neither tool; each module imports its own.
"""
