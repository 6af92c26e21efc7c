"""Reading what the user gives: plybook, cell, outlines, frames, CAD files, materials."""
