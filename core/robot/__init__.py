"""One arm model of real robots: catalogue, kinematics, joint-space timing, URDF import (docs/robots.md).

Pure Python and numpy (the URDF reader imports ``yourdfpy`` lazily); below every other core stage but
``base``, so the analysis, the workspace model, the planners' durations and the rig can share it.
"""
