"""How a run is laid out: the engine and the comm servers, in one process or two.

``runtime`` runs everything in one process (``--in-process``); ``split`` runs the engine and
the comm servers in separate processes under a supervisor (the default); ``shm`` carries
snapshots from the engine to the comm process through shared memory behind a seqlock;
``writebus`` carries client writes back over a Unix socket.

Rule: the runners stand on the scan core and on comm; only the command line and the test
harness import them.
"""
