"""The one place that knows topic names and message layouts of a recording.

Used by the simulator's writer, the ROS nodes and recorder, and the analysis.
"""
