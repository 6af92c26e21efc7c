"""The ``plyteam`` command: one module per subcommand."""
