"""A hand-made grip and drop of ply K1 in tests/data/kr210_cell that R1 (a KR 210 R2700-2) reaches: the
grip on the table, the drop on the tool's flank. Shared by the tests that time one-ply plans of that cell."""

GRIP = {
    "gripper": "R1.G1",
    "uv_mm": [200.0, 150.0],
    "angle_deg": 0.0,
    "position_mm": [-1700.0, 0.0, 900.0],
    "normal": [0.0, 0.0, 1.0],
    "direction": [1.0, 0.0, 0.0],
}
DROP = {
    "gripper": "R1.G1",
    "uv_mm": [200.0, 150.0],
    "position_mm": [800.0, -435.015, 1700.549],
    "normal": [0.0, -0.434966, 0.900447],
    "direction": [1.0, 0.0, 0.0],
    "bend_radius_mm": None,
}
