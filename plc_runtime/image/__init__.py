"""The process image: what a tag is and where its value lives.

The lowest floor of the runtime. ``iectypes`` (IEC 61131-3 elementary types and their
storage), ``tagspec`` (a tag's frozen declaration), ``tags`` (the numpy-backed image, typed
handles, snapshots, the write ticket), ``systags`` (the runtime's own ``plc.*`` and
``task.*`` tags) and ``tagtable`` (the tag table as documentation).

Rule: modules here import only each other and the standard library / numpy. They do no I/O
and never read the clock.
"""
