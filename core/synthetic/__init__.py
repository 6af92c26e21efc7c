"""Generated plybooks and tools for tests, benchmarks and ``plyteam generate``."""
