"""sitl: a PX4-compatible MAVLink software-in-the-loop quadcopter.

The distribution on PyPI is ``sitl-quadcopter`` (``pip install sitl-quadcopter``); the import
package and the console command are ``sitl``.
"""

__version__ = "0.1.0"          # the one place the version is written (pyproject reads it)
DISTRIBUTION = "sitl-quadcopter"
