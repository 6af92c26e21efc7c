"""Draping: the kinematic net, the plybook's drape plies, fit to the tool, mechanics, sag."""
