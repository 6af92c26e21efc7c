"""Video and pictures of a baked scene: AVI rendering, parallel ranges, heat-map."""
