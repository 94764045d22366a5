"""Readers of joint and tracker recordings, one module per file format.

Every tracker reader returns a :class:`~powerball_pin.measurement.logs.TrackerLog` in
metres (camera frame), with integer-nanosecond timestamps and NaN for markers lost in
a frame, wrapped in a :class:`~.formats.TrackerExport` that says how units and time
were converted. :func:`~.formats.read_tracker_file` picks the reader by name or by
the file's header (:func:`~.formats.detect_format`).

Modules: :mod:`.project_csv` (the project's CSV), :mod:`.rosbag`, :mod:`.motive`
(OptiTrack Motive CSV), :mod:`.vicon` (Vicon Nexus CSV trajectories),
:mod:`.qualisys` (QTM TSV), :mod:`.c3d_file` (C3D, optional ``c3d`` extra),
:mod:`.points` (laser-tracker point lists), :mod:`.text_table` (chunked parsing).
Importing this package loads none of them.
"""
