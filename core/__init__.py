"""plyteam core: pure Python (never imports bpy), one package per pipeline stage.

``inputs`` (plybook, cell) → ``geometry`` and ``drape`` → ``analysis`` (options, dependencies,
durations) → ``model`` (instance) → ``planning`` (schedules) → ``checks`` → ``model.plan`` (the plan
JSON); ``report`` draws, ``synthetic`` generates books, ``cli`` is the ``plyteam`` command and ``base``
the plumbing all of them share. Use it from the ``plyteam`` command or from Python.
"""
