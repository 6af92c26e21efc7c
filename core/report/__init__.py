"""Pictures for people: plots of the plybook and analysis, Gantt charts."""
