"""MCAP bags and run records: the files a run leaves.

Bag writing and reading in the ``ros2`` profile (:mod:`.writer`, :mod:`.reader`, both
re-exported by :mod:`.bag`), CDR (:mod:`.cdr`), message definitions from the ``.msg`` files
(:mod:`.msgdefs`), columnar encoding of fixed-layout messages (:mod:`.columns`), their bulk
reading through the summary's indexes (:mod:`.scan`), the rosbag2 metadata record
(:mod:`.rosbag2_metadata`), ``run.json`` (:mod:`.runinfo`) and the deferral of Ctrl-C while a
record is written (:mod:`.interrupts`).

Imports: mcap, numpy and the controller package's message builders only; nothing else of
``tbm_thrust_sim``.
"""
